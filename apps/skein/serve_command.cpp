// `skein serve --scenario S`: the online central unit — a ZeroMQ REP socket, one JSON request
// per frame, one reply per request (docs/protocol.md). The loop never ends on a client's
// message: every refusal is an error reply. It ends on `bye` or on SIGINT / SIGTERM.
#include <fmt/format.h>

#include <csignal>
#include <cstdint>
#include <iostream>
#include <memory>
#include <optional>
#include <zmq.hpp>

#include "commands.h"
#include "output.h"
#include "skein/sim/session.h"

namespace skein::cli {
namespace {

struct ServeArgs {
  std::string scenario, bind = "tcp://127.0.0.1:5555", log_dir, estimator, policy;
};

volatile std::sig_atomic_t stop_requested = 0;
extern "C" void request_stop(int) { stop_requested = 1; }

int serve(const ServeArgs& a) {
  Scenario s = load_scenario(a.scenario);
  check_reference(s, a.scenario);
  if (const auto caveat = renumbering_caveat(s)) fmt::print(stderr, "{}: warning: {}\n", a.scenario, *caveat);
  if (!a.policy.empty()) s.control.policy = parse_control_policy(a.policy, "--policy", "--policy");
  if (!a.estimator.empty()) s.simulation.estimator = parse_estimator(a.estimator, "--estimator", "--estimator");
  if (s.simulation.estimator == EstimatorKind::paper) s.simulation.estimator = EstimatorKind::ekf;
  warn_of_the_model(s, a.scenario, s.simulation.estimator);
  SessionOptions options;
  if (!a.log_dir.empty()) options.log_dir = a.log_dir;
  Session session(s, nullptr, options);

  zmq::context_t context(1);
  zmq::socket_t socket(context, zmq::socket_type::rep);
  socket.set(zmq::sockopt::linger, 0);
  // A larger message closes its peer's connection before it is read (the client sees no reply).
  socket.set(zmq::sockopt::maxmsgsize, std::int64_t{64} << 20);
  try {
    socket.bind(a.bind);
  } catch (const zmq::error_t& e) {
    throw InputError("--bind", "", fmt::format("cannot listen on {}: {}", a.bind, e.what()));
  }
  std::signal(SIGINT, request_stop);
  std::signal(SIGTERM, request_stop);
  // The endpoint bound (a wildcard port resolved) on stdout, for the client that starts us.
  fmt::print("skein serve: {} ({} UAVs, {}, {} estimator, {} policy) listening on {}\n", s.name, s.uav_count(),
             to_string(s.sensing.model), to_string(s.simulation.estimator), to_string(s.control.policy),
             socket.get(zmq::sockopt::last_endpoint));
  std::fflush(stdout);
  while (!session.finished() && !stop_requested) {
    zmq::message_t request;
    zmq::recv_result_t got;
    try {
      got = socket.recv(request, zmq::recv_flags::none);
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;
      throw;
    }
    if (!got) continue;
    // A request is one frame; the parts of a multipart message are read and refused whole.
    bool multipart = false;
    while (request.more()) {
      multipart = true;
      zmq::message_t part;
      (void)socket.recv(part, zmq::recv_flags::none);
      request = std::move(part);
    }
    const std::string reply = multipart ? session.refuse("message: expected one frame, got a multipart message")
                                        : session.handle(request.to_string_view());
    socket.send(zmq::buffer(reply), zmq::send_flags::none);
  }
  session.close_log();
  const SessionCounters& c = session.counters();
  fmt::print("skein serve: {} epochs answered, {} errors, {} duplicates, {} out of order, {} missed, "
             "{} readings dropped\n",
             c.epochs, c.errors, c.duplicates, c.out_of_order, c.missed_epochs, c.dropped_readings);
  return kSuccess;
}

}  // namespace

Command add_serve_command(CLI::App& app) {
  auto a = std::make_shared<ServeArgs>();
  CLI::App* cmd = app.add_subcommand(
      "serve", "The online central unit: epochs of measurements in, estimates, covariances and commands out "
               "(ZeroMQ REP, JSON; docs/protocol.md).");
  cmd->add_option("--scenario", a->scenario, "scenario YAML file (the swarm, its sensing, targets and control)")
      ->required();
  cmd->add_option("--bind", a->bind, "ZeroMQ endpoint to listen on (tcp://HOST:PORT, port * for any free one; "
                                     "ipc://PATH)")
      ->capture_default_str();
  cmd->add_option("--log-dir", a->log_dir,
                  "write measurements.csv, commands.csv and replies.jsonl here, flushed per epoch");
  cmd->add_option("--estimator", a->estimator, "override simulation.estimator (ml, ekf, smoother; default ekf "
                                               "when the scenario names the paper's model)")
      ->check(CLI::IsMember({"ml", "ekf", "smoother"}));
  cmd->add_option("--policy", a->policy, "override control.policy")->check(CLI::IsMember({"paper", "guarded"}));
  return [a]() -> int { return serve(*a); };
}

}  // namespace skein::cli
