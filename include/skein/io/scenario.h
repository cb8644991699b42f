#pragma once
// Scenario files: YAML, version 1 (docs/scenario-format.md).
//
// A scenario fixes the world (user position, obstacles), the swarm (start and target
// positions of UAVs 1..N, UAV 1 first: it defines the relative frame's x-axis), the
// sensing model (paper §III-A, eq. (10)–(12)), the control law's parameters (paper
// §IV, eq. (13)) and the Monte Carlo set-up.
//
// Defaults: every optional key takes the value of the canonical formation scenarios
// (docs/scenario-format.md); `uavs.start` is the only required key. Each default is written
// next to its field below. Strictness: every validation of a scenario is the reader's, and a
// file that fails one raises InputError naming the file, the key path (e.g. `uavs.start[3]`)
// and what was expected — an unknown key, a wrong type, a value out of range, a dimension
// mismatch, fewer than 3 or more than 10⁵ UAVs, a coordinate (given or generated) that is not
// finite or beyond ±10⁹ m, coincident positions, an inverted box, a start/target inside an
// obstacle, a scenario that cannot be flown safely (validate_navigation), or an unlimited
// sensing range over so many UAVs that its measurement graph cannot fit in memory
// (kMaxLinkListBytes). Nothing is silently defaulted for a misspelt key. Any byte string
// gives a Scenario or an InputError, and the checks cost O(N log N) in the UAVs (obstacles:
// O(N log M) for boxes that do not pile up on each other).
#include <cstdint>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <optional>
#include <string>
#include <vector>

#include "skein/control/controller.h"
#include "skein/core/error.h"
#include "skein/core/geometry.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// `paper`: the paper's estimation model (estimation/paper_model.h; `crlb` is accepted as its
/// alias, the name of version-1 files); `ml`, `ekf`, `smoother`: estimators of the measurements.
enum class EstimatorKind { paper, ml, ekf, smoother };
const char* to_string(EstimatorKind e);
/// Whether `e` tracks the swarm over time (ekf, smoother): its bound is the posterior CRLB.
inline bool tracks(EstimatorKind e) { return e == EstimatorKind::ekf || e == EstimatorKind::smoother; }


/// Parse helpers used by the scenario reader and the CLI; throw InputError(file, key, …).
SensingModel parse_sensing_model(const std::string& s, const std::string& file, const std::string& key);
RangingNoise parse_ranging_noise(const std::string& s, const std::string& file, const std::string& key);
ControlPolicy parse_control_policy(const std::string& s, const std::string& file, const std::string& key);
EstimatorKind parse_estimator(const std::string& s, const std::string& file, const std::string& key);





/// `simulation`: Monte Carlo set-up.
struct SimulationParams {
  int steps = 1200;       ///< K, ≥ 1
  int trials = 100;       ///< N_MC, ≥ 1
  std::uint64_t seed = 1; ///< RNG seed, ≥ 0
  EstimatorKind estimator = EstimatorKind::paper;  ///< paper (alias crlb) | ml | ekf | smoother
  /// ekf, smoother: run their posterior CRLB recursion beside the filter (the `bound` column); false
  /// saves its cost.
  bool bound = true;
  /// ekf, smoother: the length of their launch (EkfOptions / SmootherOptions::launch_epochs,
  /// ≥ 0); empty: the estimator's own default.
  std::optional<int> launch_epochs;
};

/// A walking user (`user: {path: [[x, y], …], speed: v}`, the paper's future work): at time t
/// the user is at the point of the polyline `waypoints` reached after walking v t from the first
/// waypoint, and stays at the last one. Empty: a static user.
struct UserPath {
  std::vector<Vec> waypoints;  ///< ≥ 2 D-vectors [m]
  double speed_mps = 0.0;      ///< v [m/s], 0 < v < control.speed (the formation must keep up)

  bool moving() const { return waypoints.size() >= 2; }
  /// The user's position after t seconds.
  Vec at(double t) const;
};

/// How the UAV numbered 1 was chosen (`uavs.reference`).
enum class ReferenceRule {
  given,       ///< the key's UAV K, or UAV 1 as listed without the key
  automatic,   ///< `auto`, resolved (sim/reference.h): `reference` is the UAV it chose
  unresolved,  ///< `auto` as the reader leaves it: the UAVs as listed until resolve_reference
};

struct Scenario {
  std::string name;                 ///< `name`; default: the file's stem
  int dimension = 2;                ///< `dimension` D ∈ {2, 3}; default 2
  Vec user;                         ///< `user`, D-vector [m] (a walking user: its start); default the origin
  UserPath user_path;               ///< `user: {path, speed}`; empty for a static user
  Points start;                     ///< `uavs.start`, D × N [m], column i−1 is UAV i; required (but see launch_known)
  Points target;                    ///< `uavs.target`, D × N [m]; default {shape: circle, radius: 45}
  std::vector<Box> obstacles;       ///< `obstacles`; default none
  Sensing sensing;
  ControlParams control;
  SimulationParams simulation;
  /// `uavs.reference`: the UAV of the file's lists numbered 1 here (and the first listed is
  /// numbered `reference`); every id of a log, a message and an output is this numbering.
  int reference = 1;
  /// `uavs.reference: auto` (resolve_reference, sim/reference.h, numbers the UAV it chooses)
  /// or not; the simulator and the session refuse an unresolved one.
  ReferenceRule reference_rule = ReferenceRule::given;
  /// Whether `start` is a launch formation. A scenario read for replay may give only
  /// `uavs.count` (ScenarioUse::replay): then start is D × N zeros, and the estimators start
  /// from the snapshot ML.
  bool launch_known = true;

  int uav_count() const { return static_cast<int>(start.cols()); }
  /// D × (N+1) matrix: column 0 the user, columns 1..N the UAVs at `positions` (D × N).
  Points with_user(const Points& positions) const;
};

/// Largest coordinate of a position, given or generated [m]: beyond it squared distances and
/// the 1e-9 m coincidence tolerance lose their meaning in double precision.
inline constexpr double kMaxCoordinate = 1e9;
/// The sentence a command reading UAV ids from outside (a log, a client) warns with when
/// `scenario` renumbers its UAVs (uavs.reference ≠ 1); empty otherwise.
std::optional<std::string> renumbering_caveat(const Scenario& scenario);

/// Memory a scenario may ask for its list of links when every pair measures (no
/// sensing.max_range_m, or one that spans the whole start): N(N+1)/2 pairs of the N UAVs and
/// the user, each a Link plus its entry in the neighbour list it is built from. 2 GiB: about
/// 14 600 UAVs at unlimited range.
inline constexpr double kMaxLinkListBytes = 2.0 * 1024 * 1024 * 1024;

/// Reads and validates a scenario file. Throws InputError. `uavs.reference: auto` is left
/// unresolved (the UAVs as listed): its choice needs the launch's Fisher information, which is
/// not the reader's to build (its cost stays O(N log N)); resolve_reference (sim/reference.h)
/// makes it.
/// What a scenario is read for: a flight (simulate, serve, crlb: every rule between the
/// launch, the targets, the obstacles and the control), or a replay of logged measurements
/// (localize, track): only the sensing, the obstacles and the swarm's size are needed —
/// `uavs.count` may stand in for `uavs.start`, and the navigation rules (start spacing against
/// control.safety_distance, targets, the frame of the targets) are not checked.
enum class ScenarioUse { flight, replay };

Scenario load_scenario(const std::filesystem::path& file, ScenarioUse use = ScenarioUse::flight);
/// Same, from text; `source` names it in errors (a file name, or "<string>").
Scenario parse_scenario(const std::string& yaml_text, const std::string& source, ScenarioUse use = ScenarioUse::flight);

/// Numbers UAV `uav` of the lists (1…N) 1, as `uavs.reference: uav` would: the scenario back
/// in the lists' order (undoing `reference`), then the start and target of UAV `uav` and UAV
/// 1 trade places, the targets turned about the origin into the frame they then define; sets
/// `reference` and runs validate_navigation. Throws InputError naming `file` (and leaves `s`
/// unchanged) when the renumbered scenario is not valid; std::logic_error for no such UAV.
void renumber_reference(Scenario& s, int uav, const std::string& file);

/// Refuses (InputError naming `file` and the key) a scenario that cannot be flown safely:
/// no relative frame at the start; targets closer than d_S (control.safety_distance) to each
/// other or to the user, or within d_O (control.obstacle_distance) of an obstacle; an unsafe
/// start; UAV 1's target off the frame's +x axis (UAV 1 defines it), in 3-D UAV 2's off the
/// xy-plane. The reader runs it on every file; a Scenario built in code runs it before the
/// simulator (whose precondition it is). O(N) expected in the UAVs (first violation only).
/// The errors number the UAVs as the file lists them (scenario.reference).
void validate_navigation(const Scenario& scenario, const std::string& file);

/// The circle generator of docs/scenario-format.md: N points at angle 2π(i−1)/N from +x, radius R
/// around `center` (a D-vector; in 3-D the circle lies in the plane z = center.z).
Points circle_formation(const Vec& center, double radius, int count);

/// The grid generator {shape: grid, spacing: s, count: N, columns: C, rows: R}: point k
/// (0-based) at center + s (1 + ⌊k/C⌋ mod R, k mod C[, ⌊k/(C R)⌋]) — rows of C along +y, the
/// rows stepping along +x, so the first point (UAV 1) lies on +x, the second (UAV 2) off the
/// user–UAV 1 line (the 3-D frame needs it) and the center itself is free. C defaults to ⌈√N⌉
/// (2-D) or ⌈∛N⌉ (3-D), R (3-D only: rows per layer) to C. Preconditions: spacing > 0,
/// columns, rows ≥ 1.
Points grid_formation(const Vec& center, double spacing, int count, int columns = 0, int rows = 0);

/// The sphere generator {shape: sphere, radius: R, count: N} (3-D): a spiral lattice on the
/// sphere of radius R around center, polar angle π k/(N−1) from +x, azimuth k·(golden angle)
/// about +x; the first point is center + (R, 0, 0).
Points sphere_formation(const Vec& center, double radius, int count);

/// The helix generator {shape: helix, radius: R, pitch: h, turns: T, count: N} (3-D): point k
/// at angle a = 2π T k/N, center + (R cos a, R sin a, h a/(2π)) (h: rise per turn [m]); the
/// first point is center + (R, 0, 0). T defaults to 2.
Points helix_formation(const Vec& center, double radius, double pitch, double turns, int count);

}  // namespace skein
