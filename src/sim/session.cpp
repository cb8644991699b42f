#include "skein/sim/session.h"

#include <fmt/format.h>

#include <algorithm>
#include <exception>
#include <fstream>
#include <utility>
#include <vector>

#include "skein/core/error.h"
#include "skein/io/measurement_log.h"
#include "skein/estimation/ml.h"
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

  bool asynchronous = false;  ///< measurements.csv is of version 3 (the first epoch gave reading times)
  std::vector<Reading> rows;  ///< workspace: a part's rows
  std::optional<double> baseline_m;     ///< the baseline last written (version 3)
  std::optional<RelativeFrame> frame;   ///< the pose last written (version 3)

  explicit SessionLog(const std::filesystem::path& dir) {
    std::filesystem::create_directories(dir);
    open(measurements_file, dir / "measurements.csv");
    open(commands_file, dir / "commands.csv");
    open(replies_file, dir / "replies.jsonl");
    commands = std::make_unique<CommandLogWriter>(commands_file, options());
  }
  static LogWriterOptions options() {
    LogWriterOptions o;
    o.flush_each_epoch = true;
    return o;
  }
  /// One part of epoch k at t as the estimator receives it. The measurement log's version is
  /// the first epoch's: 3 (rows at their own times, the baseline and the pose only where they
  /// change) when it gives reading times, else 2.
  void write(int k, double t, const Epoch& e, bool timed) {
    if (!measurements) {
      LogWriterOptions o = options();
      o.asynchronous = asynchronous = timed;
      measurements = std::make_unique<MeasurementLogWriter>(measurements_file, o);
    }
    if (!asynchronous) return measurements->write(k, t, e.z, e.baseline_m, e.frame);
    epoch_readings(e.z, e.baseline_m, e.frame, rows);
    const bool same = baseline_m == e.baseline_m && frame && frame->rotation == e.frame.rotation &&
                      frame->origin == e.frame.origin;
    if (same)
      rows.erase(std::remove_if(rows.begin(), rows.end(),
                                [](const Reading& r) { return r.kind == ReadingKind::baseline_m || is_pose_kind(r.kind); }),
                 rows.end());
    baseline_m = e.baseline_m;
    frame = e.frame;
    if (!rows.empty()) measurements->write(k, t, rows);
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
  std::optional<double> last_t;  ///< t_s of the last epoch answered
  std::string last_request, last_reply;
  std::vector<char> heard;       ///< per node 0..N: a link this epoch
  std::vector<std::size_t> assembly; ///< the message's readings in the order they are assembled
  std::vector<std::size_t> part; ///< the message's index of each reading of the part assembled
  std::vector<ReadingProblem> incomplete;
  std::vector<std::size_t> dropped;
  std::optional<PendingCommands> pending;

  State(Scenario s, std::unique_ptr<Estimator> e, const SessionOptions& o)
      : scenario(std::move(s)), central(scenario, std::move(e)), assembler(ReadingsModel::from(scenario)),
        silent(static_cast<std::size_t>(scenario.uav_count()), 0),
        heard(static_cast<std::size_t>(scenario.uav_count()) + 1, 0) {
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
  /// A reading left out of the reply's epoch, with its warning.
  void drop(const EpochMessage& m, const ReadingProblem& p, EpochReply& r) {
    ++counters.dropped_readings;
    r.warnings.push_back(fmt::format("{}: {}: {} (reading left out)", message_source(m.k),
                                     reading_field(m, p.index, p.key), p.message));
  }
  /// A reading's own time, else the epoch's.
  static double time_of(const EpochMessage& m, std::size_t index) { return m.times.empty() ? m.t_s : m.times[index]; }
  void reading_order(const EpochMessage& m, std::vector<std::size_t>& order, std::vector<ReadingProblem>& late) const;
  void assemble_part(const EpochMessage& m, const std::vector<std::size_t>& order, std::size_t& at, EpochReply& r);
  const Points& estimate_parts(const EpochMessage& m, const std::vector<std::size_t>& order, EpochReply& r,
                               EstimateInfo& info);
  /// The reply's silent UAVs (counted, from `heard`), covariances and reflection ambiguity.
  void report_uavs(EpochReply& r);
};

/// The order in which the epoch's readings are assembled into `order` (its storage reused):
/// as given or, when they carry their own times, by time (stably). A time after t_s, or not
/// after the last epoch's, is left out (into `late`, with its problem).
void Session::State::reading_order(const EpochMessage& m, std::vector<std::size_t>& order,
                                   std::vector<ReadingProblem>& late) const {
  order.clear();
  late.clear();
  for (std::size_t i = 0; i < m.readings.size(); ++i) {
    const double t = time_of(m, i);
    if (!m.times.empty() && (t > m.t_s || (last_t && t <= *last_t))) {
      late.push_back(
          {i, "t_s",
           last_t ? fmt::format("expected a time in ({}, {}], after the last epoch's and not after this one's, got {}",
                                *last_t, m.t_s, t)
                  : fmt::format("expected a time not after the epoch's t_s = {}, got {}", m.t_s, t)});
      continue;
    }
    order.push_back(i);
  }
  if (!m.times.empty())
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return m.times[a] < m.times[b]; });
}

/// The next part from order[at]: the readings of its time stamp up to one the part already
/// holds (an epoch without times: all of them), into `epoch`.
void Session::State::assemble_part(const EpochMessage& m, const std::vector<std::size_t>& order, std::size_t& at,
                                   EpochReply& r) {
  const double t = at < order.size() ? time_of(m, order[at]) : m.t_s;
  part.clear();
  for (; at < order.size() && time_of(m, order[at]) == t; ++at) {
    const Reading& reading = m.readings[order[at]];
    if (is_velocity_kind(reading.kind)) {  // never given to the assembler: not in `part`
      drop(m, {order[at], "kind", "a velocity row: the server moves its estimates by the commands it sent (velocity "
                                  "readings are the motion input of skein track)"}, r);
      continue;
    }
    if (!m.times.empty() && assembler.holds(reading)) break;
    part.push_back(order[at]);
    if (auto p = assembler.add(reading)) drop(m, {part[p->index], p->key, p->message}, r);
  }
  assembler.finish(epoch, &incomplete, &dropped);
  for (const ReadingProblem& p : incomplete) drop(m, {part[p.index], p.key, p.message}, r);
  counters.dropped_readings += static_cast<long>(dropped.size() - std::min(dropped.size(), incomplete.size()));
}

/// The epoch estimated in parts (EpochPart), each with its fraction of the interval
/// since the last epoch, and a last part without readings up to t_s where they end before it;
/// each part logged as the estimator receives it, before the estimate leaves. An epoch without
/// times is one part, the whole step.
const Points& Session::State::estimate_parts(const EpochMessage& m, const std::vector<std::size_t>& order,
                                             EpochReply& r, EstimateInfo& info) {
  const double interval = last_t && m.t_s > *last_t ? m.t_s - *last_t : scenario.control.dt;
  const double t0 = m.t_s - interval;
  const Vec* motion = m.user_motion ? &*m.user_motion : nullptr;
  std::fill(heard.begin(), heard.end(), 0);
  const Points* estimate = nullptr;
  double done = 0.0;
  std::size_t at = 0;
  for (bool first = true; first || at < order.size() || done < 1.0; first = false) {
    if (!first) assembler.begin_part(at < order.size() ? time_of(m, order[at]) : m.t_s);
    assemble_part(m, order, at, r);
    const double c = at == order.size() && epoch.t_s == m.t_s ? 1.0 : std::clamp((epoch.t_s - t0) / interval, done, 1.0);
    if (log) log->write(m.k, epoch.t_s, epoch, !m.times.empty());
    estimate = &central.estimate(epoch.z, epoch.known, epoch.frame, motion, &info, {c - done, first});
    done = c;
    for (const ReceivedLink& l : epoch.z.links) heard[static_cast<std::size_t>(l.i)] = heard[static_cast<std::size_t>(l.j)] = 1;
  }
  return *estimate;
}

void Session::State::report_uavs(EpochReply& r) {
  const int n = scenario.uav_count();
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
  if (!m.times.empty()) {
    if (dynamic_cast<const MlEstimator*>(central.estimator()))
      return error(fmt::format("{}: readings: a reading's own time (t_s) needs a tracker (ekf or smoother); the "
                               "snapshot ml takes one epoch's readings at one time",
                               source));
    if (log && log->measurements && !log->asynchronous)
      return error(fmt::format("{}: readings: a reading's own time (t_s), where the session's first epoch gave "
                               "none (its log holds epochs, version 2); expected the readings without times",
                               source));
  }
  EpochReply r;
  r.k = m.k;
  r.t_s = m.t_s;
  reading_order(m, assembly, incomplete);
  if (auto p = assembler.begin(m.k, assembly.empty() ? m.t_s : time_of(m, assembly.front())))
    return error(fmt::format("{}: t_s: {}", source, p->message));
  for (const ReadingProblem& p : incomplete) drop(m, p, r);
  if (log) write_pending(m.user_motion ? &*m.user_motion : nullptr);
  EstimateInfo info;
  const Points& estimate = estimate_parts(m, assembly, r, info);
  if (last_k >= 0 && m.k > last_k + 1) {
    counters.missed_epochs += m.k - last_k - 1;
    r.warnings.push_back(fmt::format("{}: k: epochs {}..{} never arrived", source, last_k + 1, m.k - 1));
  }
  if (m.reading_rows < m.readings.size()) pose_given = true;
  for (std::size_t i = 0; i < m.reading_rows; ++i)
    if (m.readings[i].i == 0 && m.readings[i].j == 0) pose_given = true;
  if (m.user_motion && !central.commands())
    r.warnings.push_back(fmt::format("{}: user_motion: ignored before the first command", source));
  r.estimate = estimate;
  r.unobservable = info.unobservable;
  Points proximity = epoch.frame.to_world(estimate);
  for (const ProximityRow& p : m.proximity) proximity.col(p.id) = p.position;
  const Points& u = central.command(estimate, epoch.frame, proximity, &stats);
  r.step = *central.commands();
  if (pose_given) r.step_world = u;
  report_uavs(r);
  // A part holds a reading or a few, which fix no UAV on their own: a timed epoch is
  // unobservable where the covariance says so.
  if (!m.times.empty()) r.unobservable = variance_beyond_floor(r.covariance);
  ++counters.epochs;
  last_k = m.k;
  last_t = m.t_s;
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
