// The served central unit (sim/session.h) against the closed loop: the same flight bit for
// bit, and every bad request answered while the session goes on.
#include "skein/sim/session.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "sim/swarm_messages.h"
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
      {row({2, 1, "range_m", 3.0, nullptr, 0.1, 7}), "expected a row [i, j, kind, value, los, sigma]"},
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
  EXPECT_NE(warnings[6].find(".sigma: only a range_m reading carries a sigma"), std::string::npos);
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
