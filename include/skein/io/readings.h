#pragma once
// Readings: what a radio logger or a live swarm reports for one epoch, and their conversion
// into the input of an estimator (sensing/received.h). The log format and the server's
// messages carry the same readings (docs/logs.md).
//
// A reading (k, t, i, j, kind, value, los) is one number about the ordered pair of nodes
// (i, j), node 0 the user and 1..N the UAVs:
//   range_m          a ranging radio's distance [m]: finite, and > 0 under the lognormal law
//                    (the paper's gaussian law z = d + v itself draws z ≤ 0 at times)
//   rss_dbm          a received power, a range under the log-distance law of docs/model.md
//                    with the scenario's calibration (sensing.ranging.reference_power_dbm P₀ at
//                    1 m, the path-loss exponent α):  d̂ = 10^((P₀ − RSS) / (10 α))
//   azimuth_deg/rad  the direction from i toward j, counter-clockwise from the relative frame's
//                    x-axis (the user's baseline toward UAV 1)
//   elevation_deg/rad (3-D) the elevation from i toward j, in [−π/2, π/2] (a reading may lie
//                    in [−π, π]: the AOA model's NLOS outliers are uniform on the circle)
//                    with an optional per-reading σ [m] (Reading::sigma), which overrides the
//                    scenario's spread for it (the gaussian law's z ~ N(d, σ²))
//   baseline_m       on the pair (0, 1): the user's distance to UAV 1, which fixes the known
//                    node at (d₁, 0[, 0]) of the relative frame (core/frame.h)
//   velocity_*_mps   on (n, n): node n's own velocity in the obstacle map's axes [m/s] (an
//                    autopilot's estimate, optical flow), every axis of the dimension, with an
//                    optional σ [m/s] per axis (Reading::sigma): the motion input of a replay
//                    without commands (sim/replay.h)
//   origin_*_m, axis_x_*, axis_y_* on (0, 0): the frame's pose in the obstacle map (the user's
//                    position and the frame's x-axis, 3-D also its y-axis, as unit vectors), used
//                    only to predict LOS against the map
// Internally a link (a, b), a < b, carries the observation functions of Δ = p_a − p_b
// (sensing/observation.h), i.e. the direction from b toward a. A reading with i > j is that
// direction as it stands (bit-exact); one with i < j is turned around: azimuth wrap(φ + π),
// elevation −ε.
//
// Conversion of one epoch (EpochAssembler): each reading is checked on its own (ids in 0..N,
// i ≠ j except the pose rows, finite values in their domain, kinds of the scenario's sensing
// model and dimension), then against the epoch (each kind once per unordered pair, one LOS
// verdict per pair, a complete pose) and at its end (a pair carries every kind the model
// measures: a range under ranging, the D − 1 angles under bearing, both under hybrid). Pairs
// enter Received in the order of their first reading. The baseline is the epoch's baseline_m,
// else its (0, 1) range, else the previous epoch's, else the scenario's launch distance; the
// pose is the epoch's, else the previous epoch's, else the scenario's launch frame.
#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/io/scenario.h"
#include "skein/sensing/measurement.h"
#include "skein/sensing/received.h"

namespace skein {

enum class ReadingKind {
  range_m,
  rss_dbm,
  azimuth_deg,
  azimuth_rad,
  elevation_deg,
  elevation_rad,
  baseline_m,
  velocity_x_mps,
  velocity_y_mps,
  velocity_z_mps,
  origin_x_m,
  origin_y_m,
  origin_z_m,
  axis_x_x,
  axis_x_y,
  axis_x_z,
  axis_y_x,
  axis_y_y,
  axis_y_z,
};

/// The kind's name as logs and messages spell it ("range_m", "axis_x_y", …).
const char* to_string(ReadingKind kind);
/// The kind named `name` exactly; empty for any other text.
std::optional<ReadingKind> parse_reading_kind(std::string_view name);
/// Every kind's name, comma-separated (for "expected one of …" messages).
const std::string& reading_kind_names();
/// Whether `kind` is a pose row (origin_*_m, axis_*_*, on the pair (0, 0)).
bool is_pose_kind(ReadingKind kind);
/// Whether `kind` is a node's own velocity (velocity_*_mps, on the pair (n, n)).
bool is_velocity_kind(ReadingKind kind);

/// One reading of one epoch (see the header).
struct Reading {
  int i = 0;
  int j = 0;
  ReadingKind kind = ReadingKind::range_m;
  double value = 0.0;
  std::optional<bool> los;  ///< the radio's own LOS (true) / NLOS (false) verdict, if it gives one
  /// A range_m reading's own standard deviation [m], if the radio gives one: it overrides the
  /// scenario's ranging law for this reading (a gaussian z ~ N(d, σ²); refused under the
  /// lognormal law).
  std::optional<double> sigma;
};

/// One epoch as an estimator takes it (sim/replay.h: estimator_input), owned.
struct Epoch {
  int k = 0;
  double t_s = 0.0;
  Received z;              ///< links (a, b), a < b, in the order of their first reading
  double baseline_m = 0.0; ///< d₁, the user's distance to UAV 1
  Points known;            ///< D × 2: the user at the origin, UAV 1 at (d₁, 0[, 0])
  RelativeFrame frame;     ///< the frame's pose in the obstacle map
  /// D × N steps sent after epoch k − 1, in its frame (command log); empty when none is known.
  std::optional<Points> commands;
  /// A walking user's own step since epoch k − 1, in its frame; empty for a static user.
  std::optional<Vec> user_motion;
  /// D × (N+1): the nodes' own velocities in the map [m/s] (velocity_*_mps; NaN columns for
  /// the nodes without one), when the epoch gives any.
  std::optional<Points> velocities;
  /// N+1: each velocity's σ per axis [m/s] (NaN: none given), beside `velocities`.
  Eigen::VectorXd velocity_sigma;
};

/// The known nodes of the relative frame for a baseline d₁: D × 2, the user at the origin and
/// UAV 1 at (d₁, 0[, 0]).
Points known_nodes(int dimension, double baseline_m);

/// What the conversion takes from a scenario.
struct ReadingsModel {
  int dimension = 2;
  int uav_count = 0;                  ///< N: node ids 0..N
  SensingModel model = SensingModel::ranging;
  std::optional<double> reference_power_dbm;  ///< P₀ [dBm at 1 m]; rss_dbm is refused without it
  double path_loss_exponent = 2.0;    ///< α
  RangingNoise noise = RangingNoise::gaussian;  ///< lognormal: a range must be > 0
  RangingLaw law = RangingLaw::rss;             ///< additive (time of flight): no rss_dbm
  double launch_baseline_m = 0.0;     ///< d₁ of the launch formation (NaN without one: the log must give it)
  RelativeFrame launch_frame;         ///< the frame of the launch formation (the world's pose)

  /// From a scenario (validated: its launch frame exists).
  static ReadingsModel from(const Scenario& scenario);
};

/// A reading the conversion refused: its index among the readings given to the epoch and what
/// was expected.
struct ReadingProblem {
  std::size_t index = 0;
  std::string key;      ///< the field at fault ("i", "value", "los", …); empty for the reading as a whole
  std::string message;  ///< what was expected and what was found
};

/// Assembles epochs from their readings, carrying the baseline and the pose from one epoch to
/// the next. Bad readings are reported, not thrown, so that a strict caller can raise an error
/// naming its own location (a file's line, a message's entry) and a lenient one can skip them.
///   assembler.begin(k, t);  for each reading: if (auto p = assembler.add(r)) …;
///   assembler.finish(epoch, &incomplete);
class EpochAssembler {
 public:
  explicit EpochAssembler(ReadingsModel model);

  /// Starts epoch k at t_s; refuses (message, nothing started) a k that does not increase on
  /// the previous epoch's, or a t_s that is not finite or goes back in time.
  std::optional<ReadingProblem> begin(int k, double t_s);
  /// Starts the next part of the epoch last begun, at t_s: its readings of a later time stamp
  /// (or the readings the part before already held), the epoch's k kept, the baseline and pose
  /// carried as between epochs (an epoch whose readings carry their own times; sim/session.h).
  /// Refuses (message, nothing started) a t_s that is not finite or goes back in time, or no
  /// epoch begun.
  std::optional<ReadingProblem> begin_part(double t_s);
  /// Adds the epoch's next reading (index: the count of add() calls since begin()); a bad one
  /// is reported and leaves the epoch as it was.
  std::optional<ReadingProblem> add(const Reading& reading);
  /// Completes the epoch into `out` (its storage reused). Pairs lacking a kind the model
  /// measures are left out and reported in `incomplete` (one problem per pair, at its first
  /// reading; `dropped` gets the indices of all their readings). A pose given in part is
  /// reported the same way and the previous pose kept.
  void finish(Epoch& out, std::vector<ReadingProblem>* incomplete, std::vector<std::size_t>* dropped = nullptr);

  /// Whether the open epoch already carries what `reading` would give: its pose row, the
  /// baseline, or its pair's range, azimuth or elevation (add() would refuse it as a duplicate;
  /// an asynchronous log's reader starts a new epoch there instead).
  bool holds(const Reading& reading) const;
  const ReadingsModel& model() const;
  /// Whether an epoch has begun and not yet finished.
  bool open() const;

  ~EpochAssembler();
  EpochAssembler(EpochAssembler&&) noexcept;
  EpochAssembler& operator=(EpochAssembler&&) noexcept;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// Where reading `index` of an epoch came from, for errors: the InputError's source and key
/// (a file "log.csv:12" and a column, or "message k=3" and "readings[4]").
using ReadingLocator = std::function<std::pair<std::string, std::string>(std::size_t index, const std::string& key)>;

/// Converts one epoch's readings strictly: the first bad reading (or, at the end, incomplete
/// pair) raises InputError located by `where`; an epoch that does not follow the previous one
/// is located at its first reading.
void convert_epoch(EpochAssembler& assembler, int k, double t_s, const std::vector<Reading>& readings,
                   const ReadingLocator& where, Epoch& out);

/// The readings of one epoch as the writers store them: every link (a, b), a < b, of `z` as
/// rows (i, j) = (b, a) in radians and metres, then the baseline and the pose rows.
void epoch_readings(const Received& z, double baseline_m, const RelativeFrame& frame, std::vector<Reading>& out);

}  // namespace skein
