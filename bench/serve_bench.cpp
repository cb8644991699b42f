// Benchmark of skein serve's reply latency (sim/session.h): one epoch request → its reply,
// parse + conversion + estimator + controller + JSON, in process (Session::handle) and
// through ZeroMQ REQ/REP over tcp://127.0.0.1 (the server loop in a thread), at N = 9 and
// N = 100 (a circle, every pair measuring; the EKF), and in a shipped scenario's flight
// (BM_ServeReplyFlight/<scenario>/<estimator>: swarm-1000 with the EKF and the smoother), and
// the message parser alone on a swarm-1000 epoch (BM_ParseEpochMessage).
// Every one past its estimator's launch: the first launch_epochs + 10 replies run untimed.
// The swarm flies on the replies' steps between iterations (not timed). Figures:
// docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <fmt/format.h>

#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <zmq.hpp>

#include "skein/estimation/ekf.h"
#include "skein/estimation/smoother.h"
#include "skein/io/protocol.h"
#include "skein/io/readings.h"
#include "skein/io/scenario.h"
#include "skein/sim/reference.h"
#include "skein/sim/session.h"
#include "skein/sim/swarm.h"

namespace {

skein::Scenario scenario(int n) {
  const std::string yaml = fmt::format(R"(version: 1
name: serve-bench-{0}
dimension: 2
uavs:
  start: {{shape: circle, radius: {1}, count: {0}}}
  target: {{shape: circle, radius: {2}}}
sensing: {{model: ranging}}
control: {{speed: 1.0, dt: 0.1, safety_distance: 0.5, obstacle_distance: 5.0, policy: guarded}}
simulation: {{steps: 100000, trials: 1, seed: 1, estimator: ekf}}
)",
                                       n, n <= 9 ? 10.0 : n / 3.0, n <= 9 ? 45.0 : n / 1.5);
  return skein::parse_scenario(yaml, "serve-bench");
}

/// The swarm's next epoch request.
std::string next_message(skein::Swarm& swarm, double dt) {
  swarm.link();
  swarm.measure();
  skein::EpochMessage m;
  m.k = swarm.k();
  m.t_s = swarm.k() * dt;
  skein::epoch_readings(swarm.received(), swarm.known()(0, 1), swarm.frame(), m.readings);
  for (Eigen::Index c = 0; c < swarm.world().cols(); ++c) m.proximity.push_back({static_cast<int>(c), swarm.world().col(c)});
  return skein::write_epoch_message(m);
}

/// Moves the swarm by a reply's world steps.
void fly(skein::Swarm& swarm, const std::string& reply) {
  const nlohmann::json r = nlohmann::json::parse(reply);
  const auto& uavs = r.at("uavs");
  skein::Points u(swarm.world().rows(), static_cast<Eigen::Index>(uavs.size()));
  for (std::size_t i = 0; i < uavs.size(); ++i)
    for (Eigen::Index d = 0; d < u.rows(); ++d) u(d, static_cast<Eigen::Index>(i)) = uavs[i].at("step_world").at(d);
  swarm.move(u);
}

/// Session::handle timed per reply after `untimed` replies.
void time_replies(benchmark::State& state, const skein::Scenario& s, int untimed) {
  skein::Session session(s);
  skein::Swarm swarm(s, 0);
  for (int k = 0; k < untimed; ++k) fly(swarm, session.handle(next_message(swarm, s.control.dt)));
  for (auto _ : state) {
    state.PauseTiming();
    const std::string request = next_message(swarm, s.control.dt);
    state.ResumeTiming();
    std::string reply = session.handle(request);
    state.PauseTiming();
    fly(swarm, reply);
    state.ResumeTiming();
  }
}

/// The circle's replies past the EKF's launch (its first launch_epochs epochs, the window's).
constexpr int kCircleUntimed = skein::EkfOptions{}.launch_epochs + 10;

void BM_ServeReply(benchmark::State& state) {
  time_replies(state, scenario(static_cast<int>(state.range(0))), kCircleUntimed);
}

void BM_ServeReplyFlight(benchmark::State& state, const std::string& name, skein::EstimatorKind estimator) {
  const std::string file = std::string(SKEIN_SOURCE_DIR) + "/scenarios/" + name + ".yaml";
  skein::Scenario s = skein::load_scenario(file);
  skein::resolve_reference(s, file);
  s.simulation.estimator = estimator;
  const int launch = estimator == skein::EstimatorKind::smoother ? skein::SmootherOptions{}.launch_epochs
                                                                 : skein::EkfOptions{}.launch_epochs;
  time_replies(state, s, launch + 10);
}

/// The message parser alone on a swarm-1000 epoch at its start (every reading a row).
void BM_ParseEpochMessage(benchmark::State& state) {
  const std::string file = std::string(SKEIN_SOURCE_DIR) + "/scenarios/swarm-1000.yaml";
  skein::Scenario s = skein::load_scenario(file);
  skein::resolve_reference(s, file);
  skein::Swarm swarm(s, 0);
  const std::string request = next_message(swarm, s.control.dt);
  const int n = s.uav_count();
  std::size_t rows = 0;
  for (auto _ : state) rows = skein::parse_message(request, s.dimension, n).epoch.reading_rows;
  state.counters["rows"] = static_cast<double>(rows);
  state.counters["MB"] = static_cast<double>(request.size()) / 1e6;
}

void BM_ServeReplyZmq(benchmark::State& state) {
  const skein::Scenario s = scenario(static_cast<int>(state.range(0)));
  zmq::context_t context(1);
  zmq::socket_t rep(context, zmq::socket_type::rep);
  rep.bind("tcp://127.0.0.1:*");
  const std::string endpoint = rep.get(zmq::sockopt::last_endpoint);
  std::thread server([&] {
    skein::Session session(s);
    while (!session.finished()) {
      zmq::message_t request;
      if (!rep.recv(request)) continue;
      const std::string reply = session.handle(request.to_string_view());
      rep.send(zmq::buffer(reply), zmq::send_flags::none);
    }
  });
  zmq::socket_t req(context, zmq::socket_type::req);
  req.connect(endpoint);
  auto ask = [&](const std::string& text) {
    req.send(zmq::buffer(text), zmq::send_flags::none);
    zmq::message_t reply;
    (void)req.recv(reply);
    return reply.to_string();
  };
  skein::Swarm swarm(s, 0);
  for (int k = 0; k < kCircleUntimed; ++k) fly(swarm, ask(next_message(swarm, s.control.dt)));
  for (auto _ : state) {
    state.PauseTiming();
    const std::string request = next_message(swarm, s.control.dt);
    state.ResumeTiming();
    std::string reply = ask(request);
    state.PauseTiming();
    fly(swarm, reply);
    state.ResumeTiming();
  }
  ask(R"({"skein":1,"type":"bye"})");
  server.join();
}

BENCHMARK(BM_ServeReply)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_ServeReplyFlight, swarm-1000/ekf, "swarm-1000", skein::EstimatorKind::ekf)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ServeReplyFlight, swarm-1000/smoother, "swarm-1000", skein::EstimatorKind::smoother)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ParseEpochMessage)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ServeReplyZmq)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);

}  // namespace
