#pragma once
// Measurement models of the paper §III-A (eq. (8)–(12)), with the ranging law, sensing range
// and 3-D elevation of docs/model.md ("Measurement models").
//
// One measurement per link (unordered pair i < j, node 0 the user), Δ = p_i − p_j,
// d = ‖Δ‖, p_ij the LOS flag; the observation functions d, φ, ε and their Jacobians are those
// of observation.h.
//
//   ranging (RSS)   σ0 = ln10/(10 α) · (σ_sh + (1 − p_ij) σ_b)                  eq. (11)
//       gaussian    z = d + v,        v ~ N(0, (σ0 d)²)                          eq. (8),(10)
//                   ln f = −ln(√(2π) σ0 d) − (z − d)² / (2 σ0² d²)
//       lognormal   z = d · exp(σ0 n), n ~ N(0, 1)    (physical RSS: ln z ~ N(ln d, σ0²))
//                   ln f = −ln(√(2π) σ0 z) − (ln z − ln d)² / (2 σ0²)
//   ranging (time of flight, `law: additive`: UWB two-way ranging)
//                   z = d + v,        v ~ N(0, σ(d)²), σ(d) = σ_m + σ_1 d  [m]
//                   (σ_m, σ_1 on LOS links; the NLOS σ_m on NLOS links)
//   Both ranging laws are range_law.h's with the link's spread σ(d) = σ_m + σ_r d: RSS σ_m = 0,
//   σ_r = σ0; time of flight σ_r = σ_1. `noise: student_t` replaces the gaussian n by a
//   Student-t variate of ν degrees of freedom (heavy tails: NLOS excess, multipath).
//   bearing (AOA)   2-D: z = wrap(φ + v), v ~ N(0, σ0_b²), wrap to (−π, π]
//                   3-D: azimuth as above and elevation ε, each + v
//                   NLOS: z ~ U(0, 2π) (an outlier, wrapped), ln f = −ln 2π per angle
//                   LOS:  ln f = −ln(√(2π) σ0_b) − wrap(z − φ)² / (2 σ0_b²)
//   hybrid          both on every link, independent.
//   Λ(z | θ) = Σ_{i<j} ln f(z_ij | θ)                                            eq. (12)
//
// ∇Λ by the chain rule: ∂ln f/∂d · ∂d/∂p_i for a range, wrap(z − φ)/σ0_b² · ∂φ/∂p_i for an
// angle (and the negatives for p_j).
#include <Eigen/Core>
#include <cmath>
#include <random>
#include <limits>
#include <optional>
#include <vector>

#include "skein/core/geometry.h"
#include "skein/sensing/observation.h"
#include "skein/sensing/range_law.h"

namespace skein {

enum class SensingModel { ranging, bearing, hybrid };
/// Whether `z` is a range the ranging law draws (range_law.h): finite, and > 0 under the
/// lognormal law (ln z). The gaussian law z = d (1 + σ0 n) has density on the whole line and
/// draws z ≤ 0 whenever n < −1/σ0; leaving those out would bias the rest long by
/// σ0 d φ(1/σ0)/Φ(1/σ0) on every link alike (0.6 % of d at σ0 = 0.39), a scale error no
/// averaging removes.
inline bool is_range_reading(double z, RangingNoise noise) {
  return range_law::visit(noise, [z](auto law) { return law.is_reading(z); });
}
const char* to_string(SensingModel m);

/// `sensing.ranging.law`: how the range's spread is given.
enum class RangingLaw {
  rss,       ///< received signal strength: σ0 from σ_sh, α and σ_b (eq. (11)), relative to d
  additive,  ///< time of flight: σ(d) = σ_m + σ_1 d in metres, the gaussian noise law
};
const char* to_string(RangingLaw law);

/// `sensing.ranging`: RSS ranging, σ0 = ln10/(10 α) (σ_sh + (1 − p_ij) σ_b), or time-of-flight
/// ranging with σ(d) = σ_m + σ_1 d.
struct RangingParams {
  RangingLaw law = RangingLaw::rss;
  double sigma_sh_db = 3.4;          ///< shadowing σ_sh [dB], > 0
  double path_loss_exponent = 2.0;   ///< α [-], > 0
  double nlos_bias_db = 3.0;         ///< σ_b [dB], ≥ 0, added to σ_sh on NLOS links
  RangingNoise noise = RangingNoise::gaussian;  ///< law of the range error
  double dof = 4.0;  ///< ν of noise: student_t, > 0 (heavier tails the smaller)
  double excess_probability = 0.1;  ///< p of noise: excess, in (0, 1): a reading's chance of an excess
  double excess_mean_m = 0.5;       ///< μ of noise: excess [m], > 0: the excess's mean
  /// P₀ [dBm]: the received power at 1 m, which turns a logged RSS reading into a range
  /// (io/readings.h); empty when the scenario gives none.
  std::optional<double> reference_power_dbm;
  // law: additive
  double sigma_m = 0.1;                 ///< σ_m [m] on LOS links, ≥ 0 (σ_m + σ_1 > 0)
  double sigma_per_m = 0.0;             ///< σ_1 [-], ≥ 0: the spread's growth per metre of distance
  std::optional<double> nlos_sigma_m;   ///< σ_m on NLOS links [m] (σ_m when empty)
  /// Per node id (0 the user, 1..N as flown) its radio's range offset o_n [m] (antenna
  /// delay): a pair's reading is d + o_i + o_j + v. Empty: none.
  std::vector<double> offsets_m;
};

/// `sensing.bearing`: AOA, z = atan2(Δy, Δx) + v, v ~ N(0, σ0_b²).
struct BearingParams {
  double sigma_deg = 10.0;  ///< σ0_b [deg], > 0
};

/// `sensing`.
struct Sensing {
  SensingModel model = SensingModel::ranging;
  RangingParams ranging;
  BearingParams bearing;
  int xi = 1;  ///< ξ ∈ {0, 1}: model awareness of the distance-dependent ranging variance
  /// Sensing range [m], > 0: only pairs within it measure (and are LOS-tested). Unlimited
  /// (+∞, the paper's every-pair model) when the key is absent.
  double max_range_m = std::numeric_limits<double>::infinity();
};


/// The numbers of the sensing model that the measurement, likelihood and Fisher code need.
struct SensorModel {
  SensingModel model = SensingModel::ranging;
  RangingNoise noise = RangingNoise::gaussian;
  range_law::Spread range_los;     ///< σ(d) of a range on LOS links (RSS: σ_m = 0, σ_r = σ0)
  range_law::Spread range_nlos;    ///< on NLOS links
  std::vector<double> range_offset_m;  ///< o_n per node id (RangingParams::offsets_m); empty: none
  double sigma_bearing_rad = 0.0;  ///< σ0_b [rad]
  int xi = 1;                      ///< ξ of the Fisher information (docs/model.md, "The anchor-free bound")
  /// Sensing range [m]: pairs farther apart do not measure (+∞: every pair).
  double max_range_m = std::numeric_limits<double>::infinity();

  /// From a scenario's `sensing` block.
  static SensorModel from(const Sensing& sensing);
  bool ranging() const { return model != SensingModel::bearing; }
  bool bearing() const { return model != SensingModel::ranging; }
  const range_law::Spread& spread(bool los) const { return los ? range_los : range_nlos; }
  /// The spread of `link`'s range: its reading's own σ where the radio gives one (a constant
  /// spread in metres, the gaussian law's), else the law's on its LOS or NLOS link.
  range_law::Spread spread(const struct Link& link) const;
  /// The known offset o_i + o_j of `link`'s range (0 without offsets).
  double offset(const struct Link& link) const;
};

/// σ0 = ln10/(10 α) (σ_sh + (1 − p) σ_b), paper eq. (11).
double ranging_sigma0(const RangingParams& params, bool los);
/// The spread σ(d) of a range under `params`' law on a LOS or NLOS link.
range_law::Spread ranging_spread(const RangingParams& params, bool los);

/// A measured pair, i < j node indices (0 = user), with its LOS flag.
struct Link {
  int i = 0;
  int j = 0;
  bool los = true;
  /// The range reading's own standard deviation [m], as a radio reports it per reading (the
  /// gaussian law's; it overrides the sensing model's spread for this link); NaN: none.
  double sigma_m = std::numeric_limits<double>::quiet_NaN();
};

inline range_law::Spread SensorModel::spread(const Link& link) const {
  const range_law::Spread& law = spread(link.los);
  return std::isnan(link.sigma_m) ? law : law.flat(link.sigma_m);
}
inline double SensorModel::offset(const Link& link) const {
  return range_offset_m.empty() ? 0.0 : range_offset_m[static_cast<std::size_t>(link.i)] +
                                            range_offset_m[static_cast<std::size_t>(link.j)];
}

/// Every pair i < j of the D × M `nodes`, each with its LOS flag against `obstacles`.
std::vector<Link> all_links(const Points& nodes, const std::vector<Box>& obstacles);

/// The pairs i < j within the sensing range (`sensing.max_range_m`: ‖p_i − p_j‖ ≤ max_range_m),
/// found by a grid neighbour search (geometry.h), each with its LOS flag; only these are
/// LOS-tested. max_range_m = +∞: all_links. Sorted by (i, j).
std::vector<Link> links_within(const Points& nodes, const std::vector<Box>& obstacles, double max_range_m);
/// The same into `out` (its storage reused: no allocation for all pairs once it has grown).
void links_within(const Points& nodes, const std::vector<Box>& obstacles, double max_range_m,
                  std::vector<Link>& out);

/// Connected components of the measurement graph over `node_count` nodes: component[n] for
/// every node (0 for the user's), numbered in order of their smallest node.
std::vector<int> link_components(int node_count, const std::vector<Link>& links);

/// One measurement vector z: one entry per link.
struct Measurements {
  std::vector<Link> links;
  Eigen::VectorXd range;    ///< z of ranging per link [m]; empty without ranging
  Eigen::MatrixXd bearing;  ///< (D−1) × links angles [rad] in (−π, π]; empty without bearing
};

/// `z` with each range less its link's known offset (SensorModel::offset): the readings the
/// ranging law's d + v describes. `z` as it is without offsets.
Measurements without_offsets(const Measurements& z, const SensorModel& model);

/// Draws z for every link (paper eq. (8)); a range carries its link's offset. `nodes` D × M, positions in the frame in which
/// bearings are referenced. Deterministic for a given rng state.
Measurements measure(const Points& nodes, const std::vector<Link>& links, const SensorModel& model,
                     std::mt19937_64& rng);

/// Λ(z | θ) of eq. (12) at the D × M `nodes`. With gradient_out, also ∇Λ with respect to
/// every node position (D × M; the caller keeps the entries of the unknowns).
/// Links with coincident nodes (d < 1e-12 m) contribute nothing.
double log_likelihood(const Measurements& z, const Points& nodes, const SensorModel& model,
                      Points* gradient_out = nullptr);

}  // namespace skein
