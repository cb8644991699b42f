#include "skein/sim/session.h"

#include <fmt/format.h>

#include <exception>
#include <fstream>
#include <utility>
#include <vector>

#include "skein/core/error.h"
#include "skein/io/measurement_log.h"
#include "skein/io/readings.h"
#include "skein/sim/central_unit.h"
#include "skein/sim/replay.h"
#include "skein/sim/simulator.h"

namespace skein {
// Named, not anonymous: Session::State holds these types (GCC's -Wsubobject-linkage).
namespace session_internal {

/// The session's log files, each written through per epoch.
struct SessionLog {
  std::ofstream measurements_file, commands_file, replies_file;
  std::unique_ptr<MeasurementLogWriter> measurements;
  std::unique_ptr<CommandLogWriter> commands;

  explicit SessionLog(const std::filesystem::path& dir) {
    std::filesystem::create_directories(dir);
    open(measurements_file, dir / "measurements.csv");
    open(commands_file, dir / "commands.csv");
    open(replies_file, dir / "replies.jsonl");
    LogWriterOptions o;
    o.flush_each_epoch = true;
    measurements = std::make_unique<MeasurementLogWriter>(measurements_file, o);
    commands = std::make_unique<CommandLogWriter>(commands_file, o);
  }
  static void open(std::ofstream& f, const std::filesystem::path& p) {
    f.open(p, std::ios::binary | std::ios::trunc);
    if (!f) throw InputError(p.string(), "", "cannot be written");
  }
  void reply(const std::string& text) {
    replies_file << text << '\n';
    replies_file.flush();
    if (!replies_file) throw std::runtime_error("cannot write replies.jsonl");
  }
};

/// A walking user's command rows, held until the next epoch brings its step.
struct PendingCommands {
  int k = 0;
  double t_s = 0.0;
  Points steps;
};

}  // namespace session_internal

using session_internal::PendingCommands;
using session_internal::SessionLog;

struct Session::State {
  Scenario scenario;
  CentralUnit central;
  EpochAssembler assembler;
  std::unique_ptr<SessionLog> log;
  SessionCounters counters;
  ControlStats stats;
  Epoch epoch;
  std::vector<int> silent;     ///< per UAV 1..N: epochs since its last reading
  bool pose_given = false;     ///< the client has sent a pose (commands in the map then)
  bool finished = false;
  int last_k = -1;
  std::string last_request, last_reply;
  std::optional<PendingCommands> pending;

  State(Scenario s, std::unique_ptr<Estimator> e, const SessionOptions& o)
      : scenario(std::move(s)), central(scenario, std::move(e)), assembler(ReadingsModel::from(scenario)),
        silent(static_cast<std::size_t>(scenario.uav_count()), 0) {
    const Points launch = scenario.with_user(scenario.start);
    central.reset(relative_frame(launch)->to_relative(launch));
    if (o.log_dir) log = std::make_unique<SessionLog>(*o.log_dir);
  }

  std::string error(const std::string& what) {
    ++counters.errors;
    return write_error_reply(what);
  }

  void write_pending(const Vec* user_step) {
    if (!pending || !log) return;
    log->commands->write(pending->k, pending->t_s, pending->steps, user_step);
    pending.reset();
  }

  std::string hello() const {
    HelloReply r;
    r.dimension = scenario.dimension;
    r.uav_count = scenario.uav_count();
    r.dt_s = scenario.control.dt;
    r.estimator = to_string(scenario.simulation.estimator);
    r.policy = to_string(scenario.control.policy);
    r.sensing = to_string(scenario.sensing.model);
    r.last_k = last_k;
    r.scenario = scenario.name;
    r.launch = scenario.with_user(scenario.start);
    r.targets = scenario.target;
    r.obstacles = scenario.obstacles;
    r.max_range_m = scenario.sensing.max_range_m;
    const SensorModel model = SensorModel::from(scenario.sensing);
    r.range_sigma0 = model.range_los.relative;
    r.range_sigma_m = model.range_los.sigma_m;
    r.range_noise = to_string(model.noise);
    r.bearing_sigma_rad = model.sigma_bearing_rad;
    r.actuation_noise_m = scenario.control.actuation_noise_m;
    return write_hello_reply(r);
  }

  std::string epoch_reply(const EpochMessage& m, std::string_view text);
  /// The reply's silent UAVs (counted), covariances and reflection ambiguity.
  void report_uavs(const Received& z, EpochReply& r);
};

void Session::State::report_uavs(const Received& z, EpochReply& r) {
  const int n = scenario.uav_count();
  std::vector<char> heard(static_cast<std::size_t>(n) + 1, 0);
  for (const ReceivedLink& l : z.links) heard[static_cast<std::size_t>(l.i)] = heard[static_cast<std::size_t>(l.j)] = 1;
  r.covariance.reserve(static_cast<std::size_t>(n));
  for (int i = 1; i <= n; ++i) {
    int& s = silent[static_cast<std::size_t>(i - 1)];
    s = heard[static_cast<std::size_t>(i)] ? 0 : s + 1;
    if (s > 0) {
      r.silent.emplace_back(i, s);
      ++counters.silent_uav_epochs;
    }
    r.covariance.push_back(central.estimator()->node_covariance(i));
  }
  r.mirror_margin = mirror_margin(r.estimate, r.covariance);
  r.ambiguous = r.mirror_margin < kMirrorSigma;
}

std::string Session::State::epoch_reply(const EpochMessage& m, std::string_view text) {
  const std::string source = message_source(m.k);
  if (last_k >= 0 && m.k == last_k) {
    if (text == last_request) {
      ++counters.duplicates;
      return last_reply;
    }
    return error(fmt::format("{}: k: epoch {} was already answered (a retry must repeat its message)", source, m.k));
  }
  if (m.k < last_k) {
    ++counters.out_of_order;
    return error(fmt::format("{}: k: out of order; expected k > {}, the last epoch answered", source, last_k));
  }
  if (auto p = assembler.begin(m.k, m.t_s)) return error(fmt::format("{}: t_s: {}", source, p->message));
  EpochReply r;
  r.k = m.k;
  r.t_s = m.t_s;
  auto warn = [&](const ReadingProblem& p) {
    ++counters.dropped_readings;
    r.warnings.push_back(fmt::format("{}: {}: {} (reading left out)", source, reading_field(m, p.index, p.key), p.message));
  };
  for (const Reading& reading : m.readings)
    if (auto p = assembler.add(reading)) warn(*p);
  std::vector<ReadingProblem> incomplete;
  std::vector<std::size_t> dropped;
  assembler.finish(epoch, &incomplete, &dropped);
  for (const ReadingProblem& p : incomplete) warn(p);
  counters.dropped_readings += static_cast<long>(dropped.size() - std::min(dropped.size(), incomplete.size()));
  if (last_k >= 0 && m.k > last_k + 1) {
    counters.missed_epochs += m.k - last_k - 1;
    r.warnings.push_back(fmt::format("{}: k: epochs {}..{} never arrived", source, last_k + 1, m.k - 1));
  }
  if (m.reading_rows < m.readings.size()) pose_given = true;
  for (std::size_t i = 0; i < m.reading_rows; ++i)
    if (m.readings[i].i == 0 && m.readings[i].j == 0) pose_given = true;
  if (m.user_motion && !central.commands())
    r.warnings.push_back(fmt::format("{}: user_motion: ignored before the first command", source));
  // The log holds what the estimator receives, before the estimate leaves.
  if (log) {
    write_pending(m.user_motion ? &*m.user_motion : nullptr);
    log->measurements->write(m.k, m.t_s, epoch.z, epoch.baseline_m, epoch.frame);
  }
  EstimateInfo info;
  const Points& estimate =
      central.estimate(epoch.z, epoch.known, epoch.frame, m.user_motion ? &*m.user_motion : nullptr, &info);
  r.estimate = estimate;
  r.unobservable = info.unobservable;
  Points proximity = epoch.frame.to_world(estimate);
  for (const ProximityRow& p : m.proximity) proximity.col(p.id) = p.position;
  const Points& u = central.command(estimate, epoch.frame, proximity, &stats);
  r.step = *central.commands();
  if (pose_given) r.step_world = u;
  report_uavs(epoch.z, r);
  ++counters.epochs;
  last_k = m.k;
  last_request.assign(text);
  last_reply = write_epoch_reply(r);
  if (log) {
    if (scenario.user_path.moving()) {
      pending = PendingCommands{m.k, m.t_s, r.step};
    } else {
      log->commands->write(m.k, m.t_s, r.step);
    }
    log->reply(last_reply);
  }
  return last_reply;
}

Session::Session(Scenario scenario, std::unique_ptr<Estimator> estimator, SessionOptions options) {
  if (!estimator) {
    if (scenario.simulation.estimator == EstimatorKind::paper)
      throw InputError(scenario.name, "simulation.estimator",
                       "the paper's model draws around the truth, which a served swarm does not give; "
                       "expected ml or ekf (--estimator)");
    estimator = make_estimator(scenario);
  }
  state_ = std::make_unique<State>(std::move(scenario), std::move(estimator), options);
}

Session::~Session() = default;
Session::Session(Session&&) noexcept = default;
Session& Session::operator=(Session&&) noexcept = default;

std::string Session::handle(std::string_view request) {
  State& s = *state_;
  Message m;
  try {
    m = parse_message(request, s.scenario.dimension, s.scenario.uav_count());
  } catch (const InputError& e) {
    return s.error(e.what());
  }
  std::string reply;
  switch (m.type) {
    case MessageType::hello:
      reply = s.hello();
      break;
    case MessageType::bye:
      close_log();
      s.finished = true;
      reply = write_bye_reply(s.counters);
      break;
    case MessageType::epoch:
      try {
        reply = s.epoch_reply(m.epoch, request);
      } catch (const InputError& e) {
        reply = s.error(e.what());
      } catch (const MeasurementError& e) {
        reply = s.error(fmt::format("{}: {}", message_source(m.epoch.k), e.what()));
      }
      break;
  }
  return reply;
}

std::string Session::refuse(const std::string& error) { return state_->error(error); }

bool Session::finished() const { return state_->finished; }
const SessionCounters& Session::counters() const { return state_->counters; }
void Session::close_log() { state_->write_pending(nullptr); }

}  // namespace skein
