#pragma once
// One flight of a swarm served online (skein serve; docs/protocol.md): requests in, replies
// out, transport-free. A Session is the central unit (sim/central_unit.h) behind the protocol
// (io/protocol.h) with the epoch conversion of io/readings.h and its own log.
//
// An epoch k:
//   - parsed strictly: a malformed message is answered with an error and changes nothing;
//   - ordered: k below the last answered epoch is refused ("out of order"); k equal to it is a
//     retry: the same bytes get the same reply again ("duplicate"), other bytes an error;
//     skipped k values are counted ("missed epochs") and the epoch is estimated as it comes;
//   - converted leniently: a reading the conversion refuses (an unknown id, a NaN or negative
//     range, an RSS with no finite range, a duplicate pair, a pair missing a kind) is left out
//     and named in the reply's warnings, the rest of the epoch is estimated;
//   - readings with their own times (docs/protocol.md): estimated in parts, one per time stamp,
//     each with its fraction of the interval since the last epoch (CentralUnit's EpochPart), a
//     last part without readings up to t_s; a time outside (t of the last epoch, t_s] is left
//     out; refused by the snapshot ML;
//   - estimated and commanded: a UAV without a reading is carried by the estimator's prediction
//     (its covariance grows) and listed with the epochs it has been silent; the controller's
//     proximity positions are the message's, else the estimates in the map through the pose.
// Log (SessionOptions::log_dir): measurements.csv and commands.csv in the formats of
// docs/logs.md (so `skein track` replays the session; measurements.csv of version 3 when the
// first epoch's readings carry their own times) and replies.jsonl (every reply sent,
// one per line), each written through to the file before the reply leaves (killing the server
// loses nothing already answered). For a walking user the command rows of epoch k are written
// with epoch k + 1, which brings the user's own step k → k + 1.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "skein/estimation/estimator.h"
#include "skein/io/protocol.h"
#include "skein/io/scenario.h"

namespace skein {

struct SessionOptions {
  /// Directory of the session's log (created; files replaced); empty: no log.
  std::optional<std::filesystem::path> log_dir;
};

class Session {
 public:
  /// Flies `scenario` (validated: validate_navigation) from its launch formation with
  /// `estimator` (null: the scenario's; the paper's model, which needs the truth, is refused
  /// with InputError).
  Session(Scenario scenario, std::unique_ptr<Estimator> estimator = nullptr, SessionOptions options = {});
  ~Session();
  Session(Session&&) noexcept;
  Session& operator=(Session&&) noexcept;

  /// The reply to one request. Never throws on a client's bytes: every refusal is an error
  /// reply. Throws only when its own log cannot be written (std::runtime_error).
  std::string handle(std::string_view request);
  /// The error reply of a request the transport refused (counted as an error).
  std::string refuse(const std::string& error);
  /// A `bye` was answered.
  bool finished() const;
  const SessionCounters& counters() const;
  /// Writes what the log still holds back (a walking user's last command rows).
  void close_log();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace skein
