#pragma once
// Internal pieces of the snapshot localizer (not installed): what its stages share, one file
// per stage (skein/estimation/localizer.h has the mathematics):
//   localizer_cost.cpp           link residuals, robust losses, each link's residual block;
//   localizer_starts.cpp         step 1 from ranges: classical MDS, SMACOF, the choice of start;
//   localizer_bearing_start.cpp  step 1 from bearings: reweighted linear least squares, sweeps;
//   localizer_solve.cpp          step 2: Levenberg–Marquardt on dense or sparse normal equations;
//   localizer_repair.cpp         after step 2: graduated robust runs, restarts, fold repair;
//   localizer.cpp                validation, the gauge, steps 3 and 4 and localize_ml.
// The residuals exactly as Levenberg–Marquardt sees them and the classical MDS start are
// reachable by the tests.
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <vector>

#include "skein/core/frame.h"
#include "skein/estimation/localizer.h"

namespace skein {

/// The residuals r of link `link` of `z` exactly as Levenberg–Marquardt sees them (the cost is
/// ½ Σ_links ‖r‖², robust losses folded in as r̃ = sign(r) √ρ(r²)), with their Jacobians
/// ∂r/∂p_i and ∂r/∂p_j ((size of r) × D), at the D-vectors pi, pj. r is empty when the link
/// carries nothing (an invalid value, an NLOS bearing without ranging). Exposed for tests
/// (analytic Jacobians against numerical differences).
struct LinkResiduals {
  Eigen::VectorXd r;
  Eigen::MatrixXd jacobian_i;
  Eigen::MatrixXd jacobian_j;
};
LinkResiduals link_residuals(const Measurements& z, std::size_t link, const SensorModel& model, const Vec& pi,
                             const Vec& pj, const LocalizerOptions& options = {});

/// Classical MDS of a complete (node_count²) distance matrix, in the gauge: user at the
/// origin, UAV 1 on +x, UAV 2 at y ≥ 0. Exposed for tests.
Points classical_mds(const Eigen::MatrixXd& distances, int dimension);

namespace localizer {

/// Two nodes closer than this [m] coincide: no direction between them.
constexpr double kCoincident = 1e-12;

/// Small vectors and matrices without heap allocation (D ≤ 3).
using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 3, 1>;
using SmallMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 3, 3>;

/// The entry of the node pair (i, j) in a node_count × node_count table.
inline std::size_t pair_index(int i, int j, int node_count) {
  return static_cast<std::size_t>(i) * static_cast<std::size_t>(node_count) + static_cast<std::size_t>(j);
}

// ---------------------------------------------------------------------------------------
// Validation and the gauge (localizer.cpp).

/// Which measurement of each link is usable.
struct Usable {
  std::vector<char> range;    ///< valid range value
  std::vector<char> bearing;  ///< valid bearing value on a LOS link (NLOS bearings carry nothing)
  int skipped = 0;
};

/// The usable measurements of `z`; throws MeasurementError on a structural error (header).
Usable validate(const Measurements& z, const SensorModel& model, int dimension, int node_count);

/// Throws std::invalid_argument unless the model's σ0 are finite and positive.
void check_model(const SensorModel& model);

/// The sign flips of the coordinates 1..D−1 (the reflections that keep the user at the
/// origin and UAV 1 on +x): flip k negates coordinate c + 1 when bit c of k is set.
Points flipped(const Points& x, int k);

/// How many flips there are in `dimension` (flip 0 the identity).
inline int flip_count(int dimension) { return 1 << (dimension - 1); }

/// Known coordinates in place: user at the origin, UAV 1 at uav1, (3-D) UAV 2 at z = 0.
void pin_known(Points& x, const Vec& uav1, const Gauge& gauge);

// ---------------------------------------------------------------------------------------
// Residual blocks (localizer_cost.cpp).

/// At most this many residuals per link: two of the gaussian range law, two angles.
constexpr int kMaxResiduals = 4;

/// What one link's cost function needs.
struct LinkData {
  std::optional<RangingNoise> range_law;  ///< the law of its range (range_law.h); none: no usable range
  double z = 1.0;  ///< range [m]
  double log_scale = 0.0;        ///< the law's log_scale(z) (range_law.h)
  range_law::Spread spread{0.0, 1.0};
  double huber = 0.0;  ///< Huber scale in σ units, 0 = off
  bool bearing = false;
  std::array<double, 2> angle{};  ///< azimuth (, elevation) [rad]
  double inv_sigma_b = 1.0;
  double cauchy_b = 0.0;  ///< Cauchy b = scale², 0 = off
  /// Optional multiplier of the Cauchy b, shared by all links of a solve (graduated
  /// non-convexity: wide first, then the nominal scale); null = 1.
  const double* cauchy_widening = nullptr;
  /// The same for the range's spread (graduated non-convexity of a heavy-tailed law); null = 1.
  const double* range_widening = nullptr;
};

/// The cost function of link `l` of `z`, from its usable measurements.
LinkData link_data(const Measurements& z, std::size_t l, const SensorModel& model, const Usable& usable,
                   const LocalizerOptions& options);

/// One link's residual block r(p_i, p_j): its residuals and, where `jacobians` and
/// jacobians[k] are not null, ∂r/∂p_i (k = 0) and ∂r/∂p_j (k = 1), row-major
/// num_residuals() × D (Ceres' CostFunction convention).
class LinkResidualBlock {
 public:
  explicit LinkResidualBlock(int residuals) : residuals_(residuals) {}
  virtual ~LinkResidualBlock() = default;
  int num_residuals() const { return residuals_; }
  virtual bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const = 0;

 private:
  int residuals_;
};

/// The residual block of one link in `dimension`, null when the link carries nothing.
std::unique_ptr<LinkResidualBlock> make_cost(int dimension, const LinkData& data);

/// One residual block and the nodes it links.
struct Term {
  std::unique_ptr<LinkResidualBlock> cost;
  int i = 0, j = 0;
  bool ranged = false;  ///< carries a range residual
  std::size_t link = 0;  ///< its link in Problem::z
};

/// total += ½ ‖r‖² of `term` at D × M positions x, residual by residual.
void add_cost(const Term& term, const Points& x, double& total);

/// ½ Σ ‖r‖² of the terms at D × M positions (the LM cost), +∞ when not finite.
double total_cost(const std::vector<Term>& terms, const Points& x);

// ---------------------------------------------------------------------------------------
// The problem and one Levenberg–Marquardt run (localizer.cpp, localizer_solve.cpp).

/// What localize_ml solves: the usable measurements, the gauge and the residual blocks (they
/// do not depend on the positions). Links between two known nodes carry nothing on θ and are
/// left out. Every block's Cauchy scale is multiplied by `widening` (the graduated
/// non-convexity of repair()), so a Problem stays where it was built.
struct Problem {
  Problem(const Measurements& z_, const SensorModel& model_, const LocalizerOptions& options_);
  Problem(const Problem&) = delete;
  Problem& operator=(const Problem&) = delete;
  ~Problem();

  const Measurements& z;
  const SensorModel& model;
  const LocalizerOptions& options;
  Usable usable;
  Gauge gauge;
  Vec u1;        ///< UAV 1's position (on the x axis)
  Points known;  ///< the known nodes' positions, zero elsewhere
  double widening = 1.0;
  double range_widening = 1.0;  ///< multiplies every range's spread (trimmed_runs in localizer_repair.cpp)
  std::vector<Term> terms;
};

/// One Levenberg–Marquardt run: its start, its estimate (the start itself when LM fails —
/// never a NaN) and cost.
struct Run {
  Points start, estimate;
  double cost = 0.0;
  bool converged = false;
  int iterations = 0;
};

/// Stage "solve": Levenberg–Marquardt on the normal equations over θ (the known coordinates
/// held), dense or sparse (LocalizerOptions::solver).
class Solve {
 public:
  Solve(const Problem& p, const Points& init);
  Solve(const Solve&) = delete;
  Solve& operator=(const Solve&) = delete;
  ~Solve();

  /// LM from `start`, the known coordinates of the estimate pinned.
  Run operator()(Points start);

 private:
  const Problem& p_;
  Points x_;
  bool sparse_ = false;  ///< sparse normal equations (else dense)
};

// ---------------------------------------------------------------------------------------
// Starts (localizer_starts.cpp, localizer_bearing_start.cpp) and repair (localizer_repair.cpp).

/// Step 1 without a caller's start. Ranges: classical MDS, the same refined by SMACOF and,
/// with bearings, the bearing start; the one of least −Λ is kept. Bearings only: the
/// reweighted linear least squares.
Points initialize(const Problem& p);

/// A restart for sparse range graphs: SMACOF from random positions (deterministic: the
/// restart number seeds it) spread like the measured ranges.
Points random_start(const Problem& p, int restart);

/// The bearing start (reweighted linear least squares and inverse iteration; see the file).
Points bearing_initialization(const Problem& p);

/// Robust sweeps over the UAVs moving each to its best ray-intersection hypothesis (bearing
/// starts, NLOS outliers; see the file).
void robust_bearing_sweeps(Points& x, const Problem& p);

/// Stage "repair" of the first run `chosen` (from the start `init`; see the file).
Run repair(Problem& p, Solve& solve, Run chosen, const Points& init, bool have_initial);

}  // namespace localizer
}  // namespace skein
