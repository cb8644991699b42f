// The served central unit (sim/session.h) against the closed loop: the same flight bit for
// bit, and every bad request answered while the session goes on.
#include "skein/sim/session.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <cmath>
#include <limits>
#include <random>
#include <nlohmann/json.hpp>
#include <string>
#include <unistd.h>

#include "sim/swarm_messages.h"
#include "skein/io/measurement_log.h"
#include "skein/io/scenario.h"
#include "skein/sim/replay.h"
#include "skein/sim/simulator.h"
#include "test_util.h"

namespace skein {
namespace {

using Json = nlohmann::json;

Scenario nlos_ekf() {
  Scenario s = test::load_shipped("paper-formation-nlos");
  s.simulation.estimator = EstimatorKind::ekf;
  s.control.policy = ControlPolicy::guarded;
  return s;
}

/// Serves scenario `s` epoch by epoch to a Swarm and flies a ClosedLoop beside it: the same
/// estimates, commands, world and so formation error, bit for bit.
void expect_served_flight_is_the_closed_loop(const Scenario& s) {
  ClosedLoop loop(s, 0);
  Swarm swarm(s, 0);
  Session session(s);
  const int n = s.uav_count();
  const int d = s.dimension;
  double served_error = 0.0, loop_error = 0.0;
  for (;;) {
    const Json reply = Json::parse(session.handle(test::swarm_epoch_message(swarm, s.control.dt)));
    ASSERT_EQ(reply.at("type"), "estimate") << reply.dump();
    ASSERT_EQ(reply.at("k"), loop.k());
    ASSERT_EQ(test::reply_columns(reply, "position", d), loop.estimate().rightCols(n)) << "k = " << loop.k();
    ASSERT_TRUE(reply.at("mirror_margin").is_number()) << reply.dump();
    EXPECT_EQ(reply.at("ambiguous").get<bool>(), reply.at("mirror_margin").get<double>() < kMirrorSigma);
    for (int i = 1; i <= n; ++i) {
      served_error += (swarm.truth().col(i) - s.target.col(i - 1)).norm();
      loop_error += (loop.truth().col(i) - s.target.col(i - 1)).norm();
    }
    if (loop.done()) break;
    swarm.move(test::reply_columns(reply, "step_world", d));
    loop.step();
    ASSERT_EQ(swarm.world(), loop.world()) << "k = " << loop.k();
    ASSERT_EQ(*loop.commands(), test::reply_columns(reply, "step", d));
  }
  EXPECT_EQ(served_error, loop_error);
  if (s.user_path.moving()) {
    EXPECT_GT((swarm.world().col(0) - s.user).norm(), 1.0);  // it walked
  }
  EXPECT_EQ(session.counters().epochs, s.simulation.steps + 1);
  EXPECT_EQ(session.counters().errors, 0);
}

// The paper's NLOS scenario, ranging and bearing.
TEST(Session, FliesThePaperNlosScenarioAsTheClosedLoop) {
  for (SensingModel model : {SensingModel::ranging, SensingModel::bearing}) {
    Scenario s = nlos_ekf();
    s.sensing.model = model;
    s.simulation.steps = 300;
    SCOPED_TRACE(to_string(model));
    expect_served_flight_is_the_closed_loop(s);
  }
}

// A walking user (its own step travels in the epoch message) and a 3-D swarm with hybrid sensing.
TEST(Session, FliesAWalkingUserAndA3dSwarmAsTheClosedLoop) {
  for (const char* name : {"corridor-walk", "indoor-3d"}) {
    Scenario s = test::load_shipped(name);
    s.simulation.estimator = EstimatorKind::ekf;
    s.simulation.steps = 150;
    SCOPED_TRACE(name);
    expect_served_flight_is_the_closed_loop(s);
  }
}

/// An epoch of the NLOS scenario's launch formation with one extra row (or none).
struct Requests {
  Scenario s = nlos_ekf();
  Swarm swarm{s, 0};
  Json epoch(int k) {
    Json m = Json::parse(test::swarm_epoch_message(swarm, s.control.dt));
    m["k"] = k;
    m["t_s"] = k * s.control.dt;
    return m;
  }
};

std::string session_error(Session& session, const std::string& request) {
  const Json r = Json::parse(session.handle(request));
  EXPECT_EQ(r.at("type"), "error") << request.substr(0, 200) << " → " << r.dump();
  return r.value("error", "");
}

TEST(Session, MalformedMessagesGetAnErrorNamingTheField) {
  Requests q;
  Session session(q.s);
  const Json good = q.epoch(0);
  auto with = [&](const std::string& key, const Json& value) {
    Json m = good;
    m[key] = value;
    return m.dump();
  };
  auto row = [&](const Json& r) {
    Json m = good;
    m["readings"].push_back(r);
    return m.dump();
  };
  const std::pair<std::string, std::string> cases[] = {
      {"{not json", "message: expected a JSON object (not valid JSON)"},
      {"[1, 2]", "message: expected a JSON object, got array"},
      {R"({"type":"hello"})", "message: skein: missing"},
      {R"({"skein":2,"type":"hello"})", "message: skein: unsupported version 2"},
      {R"({"skein":1,"type":"launch"})", "message: type: expected hello, epoch or bye"},
      {R"({"skein":1,"type":"epoch","t_s":0,"readings":[]})", "message: k: missing"},
      {with("k", -1), "message: k: expected an integer in [0,"},
      {with("k", 1.5), "message: k: expected an integer, got 1.5"},
      {with("t_s", "soon"), "message k=0: t_s: expected a number, got string"},
      {with("readings", Json::object()), "message k=0: readings: expected an array, got object"},
      {with("colour", "red"), "message k=0: colour: unknown key"},
      {row({2, 1, "range_m"}), "readings[" },
      {row({2, 1, "sonar_m", 3.0}), ".kind: expected one of range_m"},
      {row({2, 1.5, "range_m", 3.0}), ".j: expected an integer, got 1.5"},
      {row({2, 1, "range_m", "3"}), ".value: expected a number (null for NaN), got string"},
      {row({2, 1, "range_m", 3.0, "maybe"}), ".los: expected true, false"},
      {row({2, 1, "range_m", 3.0, nullptr, "wide"}), ".sigma: expected a number [m] or null, got string"},
      {row({2, 1, "range_m", 3.0, nullptr, 0.1, 0.0, 7}), "expected a row [i, j, kind, value, los, sigma, t_s]"},
      {with("user_motion", Json::array({0.1})), "message k=0: user_motion: expected an array of 2 numbers"},
      {with("proximity", Json::array({Json::array({10, 0.0, 0.0})})), "message k=0: proximity[0].id: expected an integer in [0, 9]"},
      {with("proximity", Json::array({Json::array({1, 0.0, 0.0}), Json::array({1, 0.0, 0.0})})), "proximity[1].id: node 1 given twice"},
      {with("pose", Json{{"origin", {0.0, 0.0}}}), "message k=0: pose.axis_x: missing"},
  };
  for (const auto& [request, expected] : cases) {
    const std::string e = session_error(session, request);
    EXPECT_NE(e.find(expected), std::string::npos) << "got: " << e;
  }
  EXPECT_EQ(session.counters().errors, static_cast<long>(std::size(cases)));
  // The session goes on: the good epoch is answered.
  EXPECT_EQ(Json::parse(session.handle(good.dump())).at("type"), "estimate");
  EXPECT_EQ(session.counters().epochs, 1);
}

TEST(Session, BadReadingsAreLeftOutAndNamed) {
  Requests q;
  Session session(q.s);
  Json m = q.epoch(0);
  const std::size_t rows = m["readings"].size();
  m["readings"].push_back({12, 1, "range_m", 3.0, nullptr});   // unknown node
  m["readings"].push_back({3, 1, "range_m", nullptr, nullptr}); // NaN (null)
  m["readings"].push_back({4, 1, "range_m", -2.0, nullptr});   // negative
  m["readings"].push_back({5, 1, "rss_dbm", -60.0, nullptr});  // no calibration in the scenario
  m["readings"].push_back(m["readings"][0]);                    // duplicate pair
  m["readings"].push_back({6, 1, "range_m", 3.0, nullptr, -0.1}); // a σ ≤ 0
  m["readings"].push_back({0, 1, "baseline_m", 2.0, nullptr, 0.1}); // a σ off a range
  const Json r = Json::parse(session.handle(m.dump()));
  ASSERT_EQ(r.at("type"), "estimate") << r.dump();
  const std::vector<std::string> warnings = r.at("warnings");
  ASSERT_EQ(warnings.size(), 7u) << r.dump();
  for (std::size_t w = 0; w < warnings.size(); ++w)
    EXPECT_NE(warnings[w].find("message k=0: readings[" + std::to_string(rows + w) + "]"), std::string::npos)
        << warnings[w];
  EXPECT_NE(warnings[5].find(".sigma: expected a standard deviation in m greater than 0"), std::string::npos);
  EXPECT_NE(warnings[6].find(".sigma: only a range_m reading (m) or a velocity row (m/s) carries a sigma"), std::string::npos);
  EXPECT_EQ(session.counters().dropped_readings, 7);
  for (const Json& u : r.at("uavs"))
    for (const Json& x : u.at("position")) EXPECT_TRUE(std::isfinite(x.get<double>()));
}

TEST(Session, OrderDuplicatesAndGapsAreCounted) {
  Requests q;
  Session session(q.s);
  const std::string e0 = q.epoch(0).dump(), e1 = q.epoch(1).dump();
  const std::string r0 = session.handle(e0);
  ASSERT_EQ(Json::parse(r0).at("type"), "estimate");
  EXPECT_EQ(session.handle(e0), r0);  // a retry: the same reply
  EXPECT_EQ(session.counters().duplicates, 1);
  ASSERT_EQ(Json::parse(session.handle(e1)).at("type"), "estimate");
  EXPECT_NE(session_error(session, e0).find("message k=0: k: out of order; expected k > 1"), std::string::npos);
  Json other = q.epoch(1);
  other["readings"].erase(other["readings"].begin());
  EXPECT_NE(session_error(session, other.dump()).find("already answered"), std::string::npos);
  const Json r4 = Json::parse(session.handle(q.epoch(4).dump()));
  ASSERT_EQ(r4.at("type"), "estimate");
  EXPECT_NE(r4.at("warnings").dump().find("epochs 2..3 never arrived"), std::string::npos) << r4.dump();
  const SessionCounters& c = session.counters();
  EXPECT_EQ(c.epochs, 3);
  EXPECT_EQ(c.out_of_order, 1);
  EXPECT_EQ(c.errors, 2);
  EXPECT_EQ(c.missed_epochs, 2);
  const Json bye = Json::parse(session.handle(R"({"skein":1,"type":"bye"})"));
  EXPECT_EQ(bye.at("epochs"), 3);
  EXPECT_EQ(bye.at("duplicates"), 1);
  EXPECT_TRUE(session.finished());
}

// A UAV that stops reporting is carried by the prediction: named with its silent epochs, its
// estimate finite, its covariance above what the same epochs give it when it is heard, and
// growing once the process noise wins (at first the others' links still tighten it through
// the correlations of the common frame).
TEST(Session, SilentUavIsCarriedWithGrowingCovariance) {
  Requests q;
  Session silent(q.s), heard(q.s);
  const std::string first = q.epoch(0).dump();
  ASSERT_EQ(Json::parse(silent.handle(first)).at("type"), "estimate");
  ASSERT_EQ(Json::parse(heard.handle(first)).at("type"), "estimate");
  auto trace = [](const Json& reply, int uav) {
    const Json& c = reply.at("uavs")[static_cast<std::size_t>(uav - 1)].at("covariance");
    return c[0][0].get<double>() + c[1][1].get<double>();
  };
  std::vector<double> gap, own;
  for (int k = 1; k <= 60; ++k) {
    Json m = q.epoch(k);
    const Json h = Json::parse(heard.handle(m.dump()));
    Json kept = Json::array();
    for (const Json& row : m["readings"])
      if (row[0] != 5 && row[1] != 5) kept.push_back(row);
    m["readings"] = kept;
    const Json r = Json::parse(silent.handle(m.dump()));
    ASSERT_EQ(r.at("type"), "estimate") << r.dump();
    ASSERT_EQ(r.at("silent").size(), 1u) << r.dump();
    EXPECT_EQ(r.at("silent")[0].at("id"), 5);
    EXPECT_EQ(r.at("silent")[0].at("epochs"), k);
    EXPECT_TRUE(h.at("silent").empty());
    for (const Json& x : r.at("uavs")[4].at("position")) EXPECT_TRUE(std::isfinite(x.get<double>()));
    gap.push_back(trace(r, 5) - trace(h, 5));
    own.push_back(trace(r, 5));
    EXPECT_GT(gap.back(), 0.0) << "k = " << k;
  }
  EXPECT_GT(own.back(), own[own.size() - 21]);
  EXPECT_GT(own.back(), *std::min_element(own.begin(), own.end()));
  EXPECT_EQ(silent.counters().silent_uav_epochs, 60);
}

/// The NLOS scenario with a UWB radio (additive law, σ = `sigma_m`), the EKF, no actuation
/// noise: what a test of the readings' own times needs to see the motion within an epoch.
Scenario uwb_ekf(double sigma_m) {
  Scenario s = nlos_ekf();
  s.sensing.ranging.law = RangingLaw::additive;
  s.sensing.ranging.sigma_m = sigma_m;
  s.sensing.ranging.sigma_per_m = 0.0;
  s.control.actuation_noise_m = 0.0;
  return s;
}

/// `message` with each range row of a UAV pair given its own time: the rows in turn at
/// t₀ + (r + 1)/R · Δt over the R such rows, the range remeasured there on the world moved
/// linearly from `before` to `after` (+ N(0, σ²)); the other rows (the user's links, the
/// baseline, the pose) at the epoch's t_s. `times` false: the same values without times.
Json timed_message(Json message, const Points& before, const Points& after, double dt, double sigma,
                   std::mt19937_64& rng, bool times) {
  const double t = message.at("t_s").get<double>();
  std::normal_distribution<double> noise(0.0, sigma);
  Json& rows = message.at("readings");
  std::size_t count = 0;
  for (const Json& row : rows) count += row[2] == "range_m" && row[0] != 0 && row[1] != 0;
  std::size_t r = 0;
  for (Json& row : rows) {
    while (row.size() < 6) row.push_back(nullptr);
    const bool moving = row[2] == "range_m" && row[0] != 0 && row[1] != 0;
    const double f = moving ? static_cast<double>(++r) / static_cast<double>(count) : 1.0;
    if (moving) {
      const Points w = before + f * (after - before);
      row[3] = (w.col(row[0].get<int>()) - w.col(row[1].get<int>())).norm() + noise(rng);
    }
    if (times) row.push_back(t - dt + f * dt);
  }
  return message;
}

// Readings that all carry the epoch's own time are the epoch without times: the same replies,
// bit for bit.
TEST(Session, ReadingsAtTheEpochsOwnTimeAreTheEpoch) {
  Scenario s = nlos_ekf();
  s.simulation.steps = 40;
  Swarm swarm(s, 0);
  Session plain(s), timed(s);
  for (int k = 0; k <= s.simulation.steps; ++k) {
    const Json m = Json::parse(test::swarm_epoch_message(swarm, s.control.dt));
    Json t = m;
    for (Json& row : t.at("readings")) {
      while (row.size() < 6) row.push_back(nullptr);
      row.push_back(m.at("t_s"));
    }
    const std::string a = plain.handle(m.dump()), b = timed.handle(t.dump());
    ASSERT_EQ(a, b) << "k = " << k;
    swarm.move(test::reply_columns(Json::parse(a), "step_world", s.dimension));
  }
}

// A UWB swarm whose pairs range one after another through each interval: with the readings'
// own times the server tracks the motion within the epoch; the same values given the epoch's
// time mislay it by up to a step.
TEST(Session, ReadingsSpreadOverTheIntervalAreTrackedAtTheirTimes) {
  const double sigma = 0.01;
  Scenario s = uwb_ekf(sigma);
  s.simulation.steps = 150;
  Swarm swarm(s, 0);
  Session timed(s), untimed(s);
  std::mt19937_64 rng(7);
  Points before = swarm.world();
  double timed_sq = 0.0, untimed_sq = 0.0, count = 0.0;
  for (int k = 0; k <= s.simulation.steps; ++k) {
    const Json m = Json::parse(test::swarm_epoch_message(swarm, s.control.dt));
    std::mt19937_64 same = rng;
    const Json a = Json::parse(timed.handle(timed_message(m, before, swarm.world(), s.control.dt, sigma, rng, true).dump()));
    const Json b = Json::parse(untimed.handle(timed_message(m, before, swarm.world(), s.control.dt, sigma, same, false).dump()));
    ASSERT_EQ(a.at("type"), "estimate") << a.dump();
    ASSERT_EQ(b.at("type"), "estimate") << b.dump();
    EXPECT_TRUE(a.at("warnings").empty()) << a.dump();
    if (k >= 20) {
      const Points truth = swarm.truth().rightCols(s.uav_count());
      timed_sq += (test::reply_columns(a, "position", s.dimension) - truth).squaredNorm();
      untimed_sq += (test::reply_columns(b, "position", s.dimension) - truth).squaredNorm();
      count += s.uav_count();
    }
    before = swarm.world();
    swarm.move(test::reply_columns(a, "step_world", s.dimension));
  }
  const double timed_rmse = std::sqrt(timed_sq / count), untimed_rmse = std::sqrt(untimed_sq / count);
  RecordProperty("timed_rmse_m", std::to_string(timed_rmse));
  RecordProperty("untimed_rmse_m", std::to_string(untimed_rmse));
  EXPECT_LT(timed_rmse, 0.5 * untimed_rmse) << timed_rmse << " vs " << untimed_rmse;
  EXPECT_LT(timed_rmse, 3.0 * sigma);
}

// A session of timed readings logs them at their times (measurement log version 3), and
// `skein track` on that log, with the process noise the server used (q = σ_a/√Δt), tracks what
// the server replied.
TEST(Session, TimedReadingsAreLoggedAtTheirTimesAndReplayed) {
  const double sigma = 0.02;
  Scenario s = uwb_ekf(sigma);
  s.control.actuation_noise_m = 0.02;
  s.simulation.steps = 60;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("skein-session-timed-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::vector<Points> served;
  {
    Session session(s, nullptr, SessionOptions{dir});
    Swarm swarm(s, 0);
    std::mt19937_64 rng(3);
    Points before = swarm.world();
    for (int k = 0; k <= s.simulation.steps; ++k) {
      const Json m = Json::parse(test::swarm_epoch_message(swarm, s.control.dt));
      const Json r = Json::parse(session.handle(timed_message(m, before, swarm.world(), s.control.dt, sigma, rng, true).dump()));
      ASSERT_EQ(r.at("type"), "estimate") << r.dump();
      served.push_back(test::reply_columns(r, "position", s.dimension));
      before = swarm.world();
      swarm.move(test::reply_columns(r, "step_world", s.dimension));
    }
    // Readings without times in a session whose log is of version 3 are at the epoch's time.
    EXPECT_EQ(Json::parse(session.handle(test::swarm_epoch_message(swarm, s.control.dt))).at("type"), "estimate");
    session.close_log();
  }
  std::ifstream first(dir / "measurements.csv");
  std::string version;
  std::getline(first, version);
  EXPECT_EQ(version, kMeasurementLogVersion3Line);
  MeasurementLogReader log(dir / "measurements.csv", ReadingsModel::from(s));
  CommandLogReader commands(dir / "commands.csv", s.dimension, s.uav_count());
  ReplayOptions o;
  o.process_noise_m_per_sqrt_s = s.control.actuation_noise_m / std::sqrt(s.control.dt);
  std::vector<Points> replayed(served.size());  // the last update at each epoch's time
  track(s, log, &commands, [&](const EpochEstimate& e) {
    const double k = std::round(e.t_s / s.control.dt);
    if (std::abs(e.t_s - k * s.control.dt) < 1e-9 && k >= 0 && k < static_cast<double>(served.size()))
      replayed[static_cast<std::size_t>(k)] = e.estimate.rightCols(s.uav_count());
  }, o);
  double diff_sq = 0.0, count = 0.0;
  for (std::size_t k = 1; k < served.size(); ++k) {
    ASSERT_EQ(replayed[k].cols(), s.uav_count()) << "k = " << k;
    diff_sq += (replayed[k] - served[k]).squaredNorm();
    count += s.uav_count();
  }
  const double rms = std::sqrt(diff_sq / count);
  RecordProperty("replay_vs_served_rms_m", std::to_string(rms));
  EXPECT_LT(rms, 0.1 * sigma);
  std::filesystem::remove_all(dir);
}

// A reading's time outside the epoch's interval is left out and named; the snapshot ML, and a
// session whose log already holds epochs without times, refuse timed readings.
TEST(Session, ReadingTimesAreJudged) {
  Requests q;
  Session session(q.s);
  Json m = q.epoch(0);
  ASSERT_EQ(Json::parse(session.handle(m.dump())).at("type"), "estimate");
  m = q.epoch(1);
  Json& rows = m.at("readings");
  for (std::size_t r = 0; r < 3; ++r) {
    while (rows[r].size() < 6) rows[r].push_back(nullptr);
    rows[r].push_back(r == 0 ? 0.2 : r == 1 ? 0.0 : 0.05);  // after t_s = 0.1, at the last epoch's, within
  }
  const Json reply = Json::parse(session.handle(m.dump()));
  ASSERT_EQ(reply.at("type"), "estimate") << reply.dump();
  ASSERT_EQ(reply.at("warnings").size(), 2u) << reply.dump();
  EXPECT_NE(reply.at("warnings")[0].get<std::string>().find("readings[0].t_s: expected a time in (0, 0.1]"),
            std::string::npos) << reply.dump();
  EXPECT_NE(reply.at("warnings")[1].get<std::string>().find("readings[1].t_s"), std::string::npos) << reply.dump();
  EXPECT_EQ(session.counters().dropped_readings, 2);

  Scenario ml = q.s;
  ml.simulation.estimator = EstimatorKind::ml;
  Session snapshot(ml);
  EXPECT_NE(session_error(snapshot, m.dump()).find("needs a tracker (ekf or smoother)"), std::string::npos);

  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("skein-session-mixed-" + std::to_string(::getpid()));
  {
    Session logged(q.s, nullptr, SessionOptions{dir});
    ASSERT_EQ(Json::parse(logged.handle(q.epoch(0).dump())).at("type"), "estimate");
    EXPECT_NE(session_error(logged, m.dump()).find("its log holds epochs, version 2"), std::string::npos);
    EXPECT_EQ(logged.counters().epochs, 1);
  }
  std::filesystem::remove_all(dir);
}

// A velocity row is a replay's motion input: the server, which knows the commands it sent,
// leaves it out and says so.
TEST(Session, VelocityRowsAreLeftOutAndNamed) {
  Requests q;
  Session session(q.s);
  Json m = q.epoch(0);
  m.at("readings").push_back({3, 3, "velocity_x_mps", 0.1});
  const Json r = Json::parse(session.handle(m.dump()));
  ASSERT_EQ(r.at("type"), "estimate") << r.dump();
  ASSERT_EQ(r.at("warnings").size(), 1u) << r.dump();
  EXPECT_NE(r.at("warnings")[0].get<std::string>().find(".kind: a velocity row"), std::string::npos) << r.dump();
  EXPECT_EQ(session.counters().dropped_readings, 1);
}

TEST(Session, HelloDescribesTheFlight) {
  Requests q;
  Session session(q.s);
  const Json h = Json::parse(session.handle(R"({"skein":1,"type":"hello"})"));
  EXPECT_EQ(h.at("type"), "hello");
  EXPECT_EQ(h.at("uavs"), 9);
  EXPECT_EQ(h.at("dimension"), 2);
  EXPECT_EQ(h.at("dt_s"), q.s.control.dt);
  EXPECT_EQ(h.at("estimator"), "ekf");
  EXPECT_EQ(h.at("policy"), "guarded");
  EXPECT_TRUE(h.at("last_k").is_null());
  EXPECT_EQ(h.at("launch").size(), 10u);
  EXPECT_EQ(h.at("noise").at("range_sigma0"), SensorModel::from(q.s.sensing).range_los.relative);
  EXPECT_EQ(h.at("noise").at("actuation_m"), q.s.control.actuation_noise_m);
}

TEST(Session, RefusesThePapersModel) {
  Scenario s = nlos_ekf();
  s.simulation.estimator = EstimatorKind::paper;
  EXPECT_THROW(Session{s}, InputError);
}

}  // namespace
}  // namespace skein
