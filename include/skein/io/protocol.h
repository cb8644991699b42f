#pragma once
// The messages of `skein serve` (docs/protocol.md): JSON objects, one per ZeroMQ frame,
// versioned by "skein": 1. Numbers are written in their shortest round-trip form, so a double
// crosses the protocol bit for bit.
//
// Requests (client → server):
//   {"skein":1, "type":"hello"}
//   {"skein":1, "type":"epoch", "k":K, "t_s":T,
//    "readings":[[i, j, kind, value, los, sigma, t_s], …],  the log's readings (io/readings.h):
//                                                       kind a ReadingKind name, los true /
//                                                       false / null (or left out), value
//                                                       null for a NaN, sigma the reading's
//                                                       own σ [m] (null or left out: the law's),
//                                                       t_s the reading's own time [s] (null or
//                                                       left out: the epoch's; sim/session.h)
//    "pose":{"origin":[x,y(,z)], "axis_x":[…](, "axis_y":[…])},  optional, the frame in the map
//    "user_motion":[dx,dy(,dz)],                        optional, the user's own step since k−1
//    "proximity":[[id, x, y(, z)], …]}                  optional, world positions for d_S / d_O
//   {"skein":1, "type":"bye"}
// Replies (server → client): "hello", "estimate", "bye" or
//   {"skein":1, "type":"error", "error":"message k=3: readings[2]: expected …"}.
// A message that is not such an object is refused with an InputError naming "message" (or
// "message k=K" once k is known) and the field ("readings[2].kind"); the readings' contents
// (ids, values, pairs) are the epoch conversion's to judge (io/readings.h).
#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "skein/core/geometry.h"
#include "skein/io/readings.h"

namespace skein {

inline constexpr int kProtocolVersion = 1;

enum class MessageType { hello, epoch, bye };

/// One node's position from on-board proximity sensing (world frame).
struct ProximityRow {
  int id = 0;  ///< 0 the user, 1..N the UAVs
  Vec position;
};

/// An `epoch` request.
struct EpochMessage {
  int k = 0;
  double t_s = 0.0;
  /// The `readings` rows, then the rows of `pose` (origin_*, axis_*; pair (0, 0)).
  std::vector<Reading> readings;
  std::size_t reading_rows = 0;  ///< how many of `readings` come from the `readings` field
  /// Each reading's own time [s] when some row gives one (the others, and the pose rows, at
  /// t_s); empty when none does.
  std::vector<double> times;
  std::optional<Vec> user_motion;
  std::vector<ProximityRow> proximity;
};

struct Message {
  MessageType type = MessageType::hello;
  EpochMessage epoch;  ///< type epoch only
};

/// The source and key of reading `index` of an epoch message (for errors and warnings).
std::string reading_field(const EpochMessage& m, std::size_t index, const std::string& key);
/// "message k=K".
std::string message_source(int k);

/// Parses one request for a swarm of `uav_count` UAVs in `dimension` D; InputError if it is
/// not one (see the header). Never anything else on any bytes.
Message parse_message(std::string_view text, int dimension, int uav_count);

/// The reply to `hello`: the scenario the server flies.
struct HelloReply {
  std::string scenario;  ///< its name
  int dimension = 2;
  int uav_count = 0;
  double dt_s = 0.0;
  std::string estimator, policy, sensing;
  int last_k = -1;  ///< the last epoch answered, −1 none
  Points launch;    ///< D × (N+1) launch formation in the map (column 0 the user)
  Points targets;   ///< D × N targets θ* in the relative frame
  std::vector<Box> obstacles;  ///< in the map
  double max_range_m = 0.0;    ///< sensing range (+∞: every pair; written as null)
  /// The scenario's noise, for a simulated client: a LOS range's spread σ(d) = σ_m + σ0 d
  /// (range_sigma_m, range_sigma0; lognormal: σ0 of ln z, σ_m = 0) and its law, σ0_b of a LOS
  /// bearing [rad], σ_a per step and axis [m].
  double range_sigma0 = 0.0;
  double range_sigma_m = 0.0;
  std::string range_noise;
  double bearing_sigma_rad = 0.0;
  double actuation_noise_m = 0.0;
};

/// The reply to an epoch: estimates in the relative frame of epoch k.
struct EpochReply {
  int k = 0;
  double t_s = 0.0;
  Points estimate;                          ///< D × (N+1), columns 0, 1 the known nodes
  std::vector<Eigen::MatrixXd> covariance;  ///< per UAV 1..N: D × D, empty if none
  Points step;                              ///< D × N commands, relative frame of k [m]
  std::optional<Points> step_world;         ///< the same in the map, when the client gave a pose
  std::vector<std::pair<int, int>> silent;  ///< (UAV, epochs without a reading), epochs ≥ 1
  bool unobservable = false;
  /// The estimate's mirror image's distance in its own covariance [σ] (sim/replay.h,
  /// mirror_margin; NaN: written null), and whether that is below 3σ.
  double mirror_margin = std::numeric_limits<double>::quiet_NaN();
  bool ambiguous = false;
  std::vector<std::string> warnings;
};

/// How a session went (the `bye` reply and docs/protocol.md's counting rules).
struct SessionCounters {
  long epochs = 0;            ///< epochs answered with an estimate
  long errors = 0;            ///< requests answered with an error
  long duplicates = 0;        ///< repeats of the last epoch, answered again with its reply
  long out_of_order = 0;      ///< epochs with k below the last answered (refused)
  long missed_epochs = 0;     ///< k values skipped between answered epochs
  long dropped_readings = 0;  ///< readings left out of an epoch (each with its warning)
  long silent_uav_epochs = 0; ///< Σ over epochs of the UAVs without a reading
};

/// The request of an epoch as a C++ client sends it: every reading as a row (values at full
/// precision, a NaN as null), user_motion and proximity when given; `pose` never (pose rows
/// travel among the readings).
std::string write_epoch_message(const EpochMessage& m);

std::string write_hello_reply(const HelloReply& r);
std::string write_epoch_reply(const EpochReply& r);
std::string write_bye_reply(const SessionCounters& c);
std::string write_error_reply(const std::string& error);

}  // namespace skein
