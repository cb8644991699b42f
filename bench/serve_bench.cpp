// Benchmark of skein serve's reply latency (sim/session.h): one epoch request → its reply,
// parse + conversion + EKF + controller + JSON, in process (Session::handle) and through
// ZeroMQ REQ/REP over tcp://127.0.0.1 (the server loop in a thread), at N = 9 (the paper's
// formation scenario) and N = 100 (a 100-UAV circle, every pair measuring). The swarm flies
// on the replies' steps between iterations (not timed). Figures: docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <fmt/format.h>

#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <zmq.hpp>

#include "skein/io/protocol.h"
#include "skein/io/readings.h"
#include "skein/io/scenario.h"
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

void BM_ServeReply(benchmark::State& state) {
  const skein::Scenario s = scenario(static_cast<int>(state.range(0)));
  skein::Session session(s);
  skein::Swarm swarm(s, 0);
  fly(swarm, session.handle(next_message(swarm, s.control.dt)));  // initialization (snapshot ML), not timed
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
  fly(swarm, ask(next_message(swarm, s.control.dt)));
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
BENCHMARK(BM_ServeReplyZmq)->Arg(9)->Arg(100)->Unit(benchmark::kMicrosecond);

}  // namespace
