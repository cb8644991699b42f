// `skein serve` over ZeroMQ: the paper's NLOS scenario flown by a C++ swarm against the
// server process gives the closed loop's flight bit for bit; the server survives garbage and
// a vanished client; killed with SIGKILL, its log holds every reply it sent.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "sim/swarm_messages.h"
#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

extern char** environ;

namespace fs = std::filesystem;

namespace skein {
namespace {

using Json = nlohmann::json;

std::string nlos() { return skein::test::shipped_path("paper-formation-nlos"); }

/// A `skein serve` process on a free localhost port; SIGKILLed if still running at the end.
class ServerProcess {
 public:
  explicit ServerProcess(std::vector<std::string> args) {
    args.insert(args.begin(), {SKEIN_CLI, "serve", "--bind", "tcp://127.0.0.1:*"});
    int fds[2];
    if (::pipe(fds) != 0) throw std::runtime_error("pipe");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, SKEIN_CLI, &actions, nullptr, argv.data(), environ) != 0) throw std::runtime_error("spawn");
    posix_spawn_file_actions_destroy(&actions);
    ::close(fds[1]);
    out_ = ::fdopen(fds[0], "r");
    char line[1024] = {};
    if (!std::fgets(line, sizeof line, out_)) throw std::runtime_error("skein serve printed nothing");
    const std::string text(line);
    const std::size_t at = text.find("listening on ");
    if (at == std::string::npos) throw std::runtime_error("unexpected: " + text);
    endpoint_ = text.substr(at + 13, text.find_last_not_of("\r\n") - at - 12);
  }
  ~ServerProcess() {
    if (pid_ > 0) kill9();
    if (out_) std::fclose(out_);
  }
  const std::string& endpoint() const { return endpoint_; }
  void kill9() {
    ::kill(pid_, SIGKILL);
    wait();
  }
  /// Waits for the process; its exit code (−1 if killed by a signal).
  int wait() {
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

 private:
  pid_t pid_ = -1;
  FILE* out_ = nullptr;
  std::string endpoint_;
};

/// A REQ client; every request gets its reply within 20 s or the test fails.
class Client {
 public:
  explicit Client(const std::string& endpoint) : socket_(context_, zmq::socket_type::req) {
    socket_.set(zmq::sockopt::linger, 0);
    socket_.set(zmq::sockopt::rcvtimeo, 20000);
    socket_.connect(endpoint);
  }
  Json ask(const std::string& request) {
    socket_.send(zmq::buffer(request), zmq::send_flags::none);
    zmq::message_t reply;
    if (!socket_.recv(reply)) throw std::runtime_error("no reply within 20 s");
    return Json::parse(reply.to_string_view());
  }
  Json ask_multipart(const std::vector<std::string>& parts) {
    for (std::size_t p = 0; p < parts.size(); ++p)
      socket_.send(zmq::buffer(parts[p]), p + 1 < parts.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
    zmq::message_t reply;
    if (!socket_.recv(reply)) throw std::runtime_error("no reply within 20 s");
    return Json::parse(reply.to_string_view());
  }
  void send_only(const std::string& request) { socket_.send(zmq::buffer(request), zmq::send_flags::none); }

 private:
  zmq::context_t context_{1};
  zmq::socket_t socket_;
};

Scenario ekf_scenario() {
  Scenario s = load_scenario(nlos());
  s.simulation.estimator = EstimatorKind::ekf;
  s.control.policy = ControlPolicy::guarded;
  return s;
}

TEST(Serve, FliesThePaperNlosScenarioBitForBitAsTheClosedLoop) {
  const Scenario s = ekf_scenario();
  ServerProcess server({"--scenario", nlos(), "--estimator", "ekf", "--policy", "guarded"});
  Client client(server.endpoint());
  const Json hello = client.ask(R"({"skein":1,"type":"hello"})");
  ASSERT_EQ(hello.at("uavs"), s.uav_count());
  ClosedLoop loop(s, 0);
  Swarm swarm(s, 0);
  const int n = s.uav_count();
  for (;;) {
    const Json reply = client.ask(test::swarm_epoch_message(swarm, s.control.dt));
    ASSERT_EQ(reply.at("type"), "estimate") << reply.dump();
    ASSERT_EQ(test::reply_columns(reply, "position", 2), loop.estimate().rightCols(n)) << "k = " << loop.k();
    if (loop.done()) break;
    swarm.move(test::reply_columns(reply, "step_world", 2));
    loop.step();
    ASSERT_EQ(swarm.world(), loop.world()) << "k = " << loop.k();
  }
  // The formation error of the served flight is the closed loop's: the same positions.
  EXPECT_EQ(step_metrics(loop).estimation_error2,
            (loop.estimate().rightCols(n - 1) - swarm.truth().rightCols(n - 1)).squaredNorm() / (n - 1));
  const Json bye = client.ask(R"({"skein":1,"type":"bye"})");
  EXPECT_EQ(bye.at("epochs"), s.simulation.steps + 1);
  EXPECT_EQ(server.wait(), 0);
}

TEST(Serve, SurvivesGarbageAndAVanishedClient) {
  const Scenario s = ekf_scenario();
  ServerProcess server({"--scenario", nlos()});
  Swarm swarm(s, 0);
  {
    Client client(server.endpoint());
    EXPECT_EQ(client.ask("\xff\xfe garbage").at("type"), "error");
    EXPECT_EQ(client.ask("").at("type"), "error");
    EXPECT_EQ(client.ask_multipart({"{\"skein\":1,", "\"type\":\"hello\"}"}).at("type"), "error");
    EXPECT_EQ(client.ask(test::swarm_epoch_message(swarm, s.control.dt)).at("type"), "estimate");
    swarm.move(Points::Zero(2, s.uav_count()));
    client.send_only(test::swarm_epoch_message(swarm, s.control.dt));  // epoch 1, then vanishes
  }
  ::usleep(200000);
  Client next(server.endpoint());
  const Json hello = next.ask(R"({"skein":1,"type":"hello"})");
  EXPECT_EQ(hello.at("last_k"), 1);  // the vanished client's epoch was answered into the void
  EXPECT_EQ(next.ask(R"({"skein":1,"type":"bye"})").at("type"), "bye");
  EXPECT_EQ(server.wait(), 0);
}

/// The replies of a log directory's replies.jsonl, one per line.
std::vector<Json> logged_replies(const fs::path& dir) {
  std::ifstream in(dir / "replies.jsonl");
  std::vector<Json> out;
  for (std::string line; std::getline(in, line);) out.push_back(Json::parse(line));
  return out;
}

// Killed with SIGKILL in the middle of a flight, the server's log holds every reply it sent,
// and `skein track` on its measurement and command logs gives the estimates of those replies
// bit for bit.
TEST(Serve, KilledMidFlightItsLogGivesTheRepliesItSent) {
  const Scenario s = ekf_scenario();
  const fs::path dir = fs::temp_directory_path() / ("skein-serve-kill-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ServerProcess server({"--scenario", nlos(), "--estimator", "ekf", "--log-dir", dir.string()});
  Client client(server.endpoint());
  Swarm swarm(s, 0);
  std::vector<Json> sent;
  for (int k = 0; k < 40; ++k) {
    sent.push_back(client.ask(test::swarm_epoch_message(swarm, s.control.dt)));
    ASSERT_EQ(sent.back().at("type"), "estimate");
    swarm.move(test::reply_columns(sent.back(), "step_world", 2));
  }
  client.send_only(test::swarm_epoch_message(swarm, s.control.dt));  // epoch 40 in flight
  server.kill9();
  const std::vector<Json> logged = logged_replies(dir);
  ASSERT_GE(logged.size(), sent.size());
  ASSERT_LE(logged.size(), sent.size() + 1);
  for (std::size_t k = 0; k < sent.size(); ++k) EXPECT_EQ(logged[k], sent[k]) << "k = " << k;
  // `skein track` on the server's log: every estimate it replied, bit for bit.
  const std::string track = std::string(SKEIN_CLI) + " track " + (dir / "measurements.csv").string() +
                            " --commands " + (dir / "commands.csv").string() + " --scenario " + nlos() +
                            " --out " + (dir / "track").string() + " >/dev/null 2>&1";
  ASSERT_EQ(std::system(track.c_str()), 0) << track;
  std::ifstream csv(dir / "track" / "estimates.csv");
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  ASSERT_EQ(line.rfind("k,t_s,uav,x_m,y_m,", 0), 0u) << line;
  std::size_t rows = 0;
  while (std::getline(csv, line)) {
    std::stringstream fields(line);
    std::string k, t, uav, x, y;
    std::getline(fields, k, ',');
    std::getline(fields, t, ',');
    std::getline(fields, uav, ',');
    std::getline(fields, x, ',');
    std::getline(fields, y, ',');
    const std::size_t e = std::stoul(k);
    if (e >= sent.size()) continue;
    const Json& position = logged[e].at("uavs")[std::stoul(uav) - 1].at("position");
    EXPECT_EQ(std::stod(x), position[0].get<double>()) << line;
    EXPECT_EQ(std::stod(y), position[1].get<double>()) << line;
    ++rows;
  }
  EXPECT_EQ(rows, sent.size() * static_cast<std::size_t>(s.uav_count()));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace skein
