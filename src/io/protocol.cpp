#include "skein/io/protocol.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "skein/core/error.h"

namespace skein {
namespace {

using Json = nlohmann::json;

const char* type_name(const Json& v) { return v.type_name(); }

/// A value as an error message quotes it: its JSON text, cut after 40 characters.
std::string shown(const Json& v) {
  std::string text = v.dump(-1, ' ', false, Json::error_handler_t::replace);
  if (text.size() > 40) {
    std::size_t cut = 40;
    while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;  // a whole UTF-8 character
    text = text.substr(0, cut) + "…";
  }
  return text;
}

/// Raises the error of field `key` of the message from `source`.
[[noreturn]] void bad(const std::string& source, const std::string& key, const std::string& what) {
  throw InputError(source, key, what);
}

int integer(const Json& v, const std::string& source, const std::string& key, long long lo, long long hi) {
  if (!v.is_number_integer())
    bad(source, key, fmt::format("expected an integer, got {}", v.is_number() ? shown(v) : type_name(v)));
  const long long x = v.is_number_unsigned() && v.get<unsigned long long>() > static_cast<unsigned long long>(hi)
                          ? hi + 1
                          : v.get<long long>();
  if (x < lo || x > hi) bad(source, key, fmt::format("expected an integer in [{}, {}], got {}", lo, hi, shown(v)));
  return static_cast<int>(x);
}

double finite_number(const Json& v, const std::string& source, const std::string& key) {
  if (!v.is_number()) bad(source, key, fmt::format("expected a number, got {}", type_name(v)));
  const double x = v.get<double>();
  if (!std::isfinite(x)) bad(source, key, fmt::format("expected a finite number, got {}", shown(v)));
  return x;
}

Vec vector_of(const Json& v, int dimension, const std::string& source, const std::string& key) {
  if (!v.is_array() || v.size() != static_cast<std::size_t>(dimension))
    bad(source, key, fmt::format("expected an array of {} numbers, got {}", dimension,
                                 v.is_array() ? fmt::format("{} entries", v.size()) : type_name(v)));
  Vec out(dimension);
  for (int d = 0; d < dimension; ++d) out[d] = finite_number(v[static_cast<std::size_t>(d)], source, fmt::format("{}[{}]", key, d));
  return out;
}

constexpr const char* kReadingFields[] = {"i", "j", "kind", "value", "los", "sigma"};

/// Row `index` of an epoch's readings. Its key ("readings[4].kind") is made only for an error:
/// a large swarm's epoch holds tens of thousands of rows.
Reading reading_of(const Json& row, int uav_count, const std::string& source, std::size_t index) {
  auto key = [&] { return fmt::format("readings[{}]", index); };
  if (!row.is_array() || row.size() < 4 || row.size() > 6)
    bad(source, key(), fmt::format("expected a row [i, j, kind, value, los, sigma] (los and sigma optional), got {}",
                                   row.is_array() ? fmt::format("{} entries", row.size()) : type_name(row)));
  auto field = [&](int f) { return fmt::format("{}.{}", key(), kReadingFields[f]); };
  Reading r;
  // Ids outside 0..N are the conversion's to report; only an integer is required here.
  const long long wide = std::numeric_limits<int>::max();
  auto id = [&](int f) {
    const Json& v = row[static_cast<std::size_t>(f)];
    if (v.is_number_unsigned()) {
      const unsigned long long x = v.get<unsigned long long>();
      if (x <= static_cast<unsigned long long>(wide)) return static_cast<int>(x);
    } else if (v.is_number_integer()) {
      const long long x = v.get<long long>();
      if (x >= -wide) return static_cast<int>(x);
    }
    return integer(v, source, field(f), -wide, wide);  // the common checks and their messages
  };
  r.i = id(0);
  r.j = id(1);
  (void)uav_count;
  if (!row[2].is_string()) bad(source, field(2), fmt::format("expected a kind name, got {}", type_name(row[2])));
  const std::optional<ReadingKind> kind = parse_reading_kind(row[2].get_ref<const std::string&>());
  if (!kind) bad(source, field(2), fmt::format("expected one of {}, got {}", reading_kind_names(), shown(row[2])));
  r.kind = *kind;
  if (row[3].is_null()) {
    r.value = std::numeric_limits<double>::quiet_NaN();  // JSON writes a NaN as null
  } else if (row[3].is_number()) {
    r.value = row[3].get<double>();
  } else {
    bad(source, field(3), fmt::format("expected a number (null for NaN), got {}", type_name(row[3])));
  }
  if (row.size() >= 5 && !row[4].is_null()) {
    const Json& los = row[4];
    if (los.is_boolean()) {
      r.los = los.get<bool>();
    } else if (los.is_string() && (los == "los" || los == "nlos")) {
      r.los = los == "los";
    } else {
      bad(source, field(4), fmt::format("expected true, false, \"los\", \"nlos\" or null, got {}", shown(los)));
    }
  }
  if (row.size() == 6 && !row[5].is_null()) {  // its domain is the conversion's to check
    if (!row[5].is_number()) bad(source, field(5), fmt::format("expected a number [m] or null, got {}", type_name(row[5])));
    r.sigma = row[5].get<double>();
  }
  return r;
}

void pose_readings(const Json& pose, int dimension, const std::string& source, std::vector<Reading>& out) {
  if (!pose.is_object()) bad(source, "pose", fmt::format("expected an object, got {}", type_name(pose)));
  const std::vector<std::string> axes = dimension == 3 ? std::vector<std::string>{"origin", "axis_x", "axis_y"}
                                                       : std::vector<std::string>{"origin", "axis_x"};
  for (const auto& [name, value] : pose.items())
    if (std::find(axes.begin(), axes.end(), name) == axes.end())
      bad(source, "pose." + name, fmt::format("unknown key; expected {}", fmt::join(axes, ", ")));
  const ReadingKind first[] = {ReadingKind::origin_x_m, ReadingKind::axis_x_x, ReadingKind::axis_y_x};
  for (std::size_t a = 0; a < axes.size(); ++a) {
    if (!pose.contains(axes[a])) bad(source, "pose." + axes[a], "missing");
    const Vec v = vector_of(pose[axes[a]], dimension, source, "pose." + axes[a]);
    // origin_x_m, origin_y_m, origin_z_m (and the axes alike) are consecutive kinds.
    for (int d = 0; d < dimension; ++d)
      out.push_back({0, 0, static_cast<ReadingKind>(static_cast<int>(first[a]) + d), v[d], std::nullopt, std::nullopt});
  }
}

constexpr const char* kEpochKeys[] = {"skein", "type", "k", "t_s", "readings", "pose", "user_motion", "proximity"};

EpochMessage epoch_of(const Json& m, int dimension, int uav_count) {
  EpochMessage e;
  if (!m.contains("k")) bad("message", "k", "missing (the epoch's index, an integer ≥ 0)");
  e.k = integer(m["k"], "message", "k", 0, std::numeric_limits<int>::max());
  const std::string source = message_source(e.k);
  for (const auto& [name, value] : m.items())
    if (std::find(std::begin(kEpochKeys), std::end(kEpochKeys), name) == std::end(kEpochKeys))
      bad(source, name, fmt::format("unknown key; expected {}", fmt::join(kEpochKeys, ", ")));
  if (!m.contains("t_s")) bad(source, "t_s", "missing (the epoch's time [s])");
  e.t_s = finite_number(m["t_s"], source, "t_s");
  if (!m.contains("readings")) bad(source, "readings", "missing (an array of [i, j, kind, value, los] rows)");
  const Json& rows = m["readings"];
  if (!rows.is_array()) bad(source, "readings", fmt::format("expected an array, got {}", type_name(rows)));
  e.readings.reserve(rows.size());
  for (std::size_t r = 0; r < rows.size(); ++r)
    e.readings.push_back(reading_of(rows[r], uav_count, source, r));
  e.reading_rows = e.readings.size();
  if (m.contains("pose")) pose_readings(m["pose"], dimension, source, e.readings);
  if (m.contains("user_motion")) e.user_motion = vector_of(m["user_motion"], dimension, source, "user_motion");
  if (m.contains("proximity")) {
    const Json& p = m["proximity"];
    if (!p.is_array()) bad(source, "proximity", fmt::format("expected an array of [id, x, y{}] rows, got {}",
                                                            dimension == 3 ? ", z" : "", type_name(p)));
    std::vector<char> seen(static_cast<std::size_t>(uav_count) + 1, 0);
    for (std::size_t r = 0; r < p.size(); ++r) {
      const std::string key = fmt::format("proximity[{}]", r);
      const Json& row = p[r];
      if (!row.is_array() || row.size() != static_cast<std::size_t>(dimension) + 1)
        bad(source, key, fmt::format("expected a row [id, x, y{}], got {}", dimension == 3 ? ", z" : "",
                                     row.is_array() ? fmt::format("{} entries", row.size()) : type_name(row)));
      ProximityRow pr;
      pr.id = integer(row[0], source, key + ".id", 0, uav_count);
      if (seen[static_cast<std::size_t>(pr.id)]) bad(source, key + ".id", fmt::format("node {} given twice", pr.id));
      seen[static_cast<std::size_t>(pr.id)] = 1;
      pr.position.resize(dimension);
      for (int d = 0; d < dimension; ++d)
        pr.position[d] = finite_number(row[static_cast<std::size_t>(d) + 1], source, fmt::format("{}[{}]", key, d + 1));
      e.proximity.push_back(std::move(pr));
    }
  }
  return e;
}

Json array_of(const Eigen::Ref<const Eigen::VectorXd>& v) {
  Json a = Json::array();
  for (Eigen::Index d = 0; d < v.size(); ++d) a.push_back(v[d]);
  return a;
}

Json with_version(const char* type) { return Json{{"skein", kProtocolVersion}, {"type", type}}; }

}  // namespace

std::string message_source(int k) { return fmt::format("message k={}", k); }

std::string reading_field(const EpochMessage& m, std::size_t index, const std::string& key) {
  if (index >= m.reading_rows) return "pose";
  return key.empty() ? fmt::format("readings[{}]", index) : fmt::format("readings[{}].{}", index, key);
}

Message parse_message(std::string_view text, int dimension, int uav_count) {
  const Json m = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (m.is_discarded()) bad("message", "", "expected a JSON object (not valid JSON)");
  if (!m.is_object()) bad("message", "", fmt::format("expected a JSON object, got {}", type_name(m)));
  if (!m.contains("skein")) bad("message", "skein", fmt::format("missing (the protocol version, {})", kProtocolVersion));
  if (m["skein"] != kProtocolVersion)
    bad("message", "skein", fmt::format("unsupported version {}; expected {}", shown(m["skein"]), kProtocolVersion));
  if (!m.contains("type")) bad("message", "type", "missing (hello, epoch or bye)");
  const Json& type = m["type"];
  Message out;
  if (type == "hello") {
    out.type = MessageType::hello;
  } else if (type == "bye") {
    out.type = MessageType::bye;
  } else if (type == "epoch") {
    out.type = MessageType::epoch;
    out.epoch = epoch_of(m, dimension, uav_count);
  } else {
    bad("message", "type", fmt::format("expected hello, epoch or bye, got {}", shown(type)));
  }
  return out;
}

std::string write_epoch_message(const EpochMessage& m) {
  Json j = with_version("epoch");
  j["k"] = m.k;
  j["t_s"] = m.t_s;
  Json rows = Json::array();
  for (const Reading& r : m.readings) {
    Json row{r.i, r.j, to_string(r.kind), std::isfinite(r.value) ? Json(r.value) : Json(nullptr)};
    row.push_back(r.los ? Json(*r.los) : Json(nullptr));
    rows.push_back(std::move(row));
  }
  j["readings"] = std::move(rows);
  if (m.user_motion) j["user_motion"] = array_of(*m.user_motion);
  if (!m.proximity.empty()) {
    Json p = Json::array();
    for (const ProximityRow& r : m.proximity) {
      Json row = array_of(r.position);
      row.insert(row.begin(), r.id);
      p.push_back(std::move(row));
    }
    j["proximity"] = std::move(p);
  }
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

Json points_json(const Points& p) {
  Json a = Json::array();
  for (Eigen::Index c = 0; c < p.cols(); ++c) a.push_back(array_of(p.col(c)));
  return a;
}

std::string write_hello_reply(const HelloReply& r) {
  Json j = with_version("hello");
  j["scenario"] = r.scenario;
  j["dimension"] = r.dimension;
  j["uavs"] = r.uav_count;
  j["dt_s"] = r.dt_s;
  j["estimator"] = r.estimator;
  j["policy"] = r.policy;
  j["sensing"] = r.sensing;
  j["last_k"] = r.last_k < 0 ? Json(nullptr) : Json(r.last_k);
  j["launch"] = points_json(r.launch);
  j["targets"] = points_json(r.targets);
  Json boxes = Json::array();
  for (const Box& b : r.obstacles) boxes.push_back(Json{{"min", array_of(b.min)}, {"max", array_of(b.max)}});
  j["obstacles"] = std::move(boxes);
  j["max_range_m"] = std::isfinite(r.max_range_m) ? Json(r.max_range_m) : Json(nullptr);
  j["noise"] = Json{{"range_sigma0", r.range_sigma0},
                    {"range_sigma_m", r.range_sigma_m},
                    {"range_law", r.range_noise},
                    {"bearing_sigma_rad", r.bearing_sigma_rad},
                    {"actuation_m", r.actuation_noise_m}};
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

std::string write_epoch_reply(const EpochReply& r) {
  Json j = with_version("estimate");
  j["k"] = r.k;
  j["t_s"] = r.t_s;
  j["unobservable"] = r.unobservable;
  Json uavs = Json::array();
  for (Eigen::Index i = 1; i < r.estimate.cols(); ++i) {
    Json u{{"id", i}, {"position", array_of(r.estimate.col(i))}};
    const auto c = static_cast<std::size_t>(i - 1);
    if (c < r.covariance.size() && r.covariance[c].size() > 0) {
      Json rows = Json::array();
      for (Eigen::Index a = 0; a < r.covariance[c].rows(); ++a) rows.push_back(array_of(r.covariance[c].row(a).transpose()));
      u["covariance"] = std::move(rows);
    } else {
      u["covariance"] = nullptr;
    }
    u["step"] = array_of(r.step.col(i - 1));
    if (r.step_world) u["step_world"] = array_of(r.step_world->col(i - 1));
    uavs.push_back(std::move(u));
  }
  j["uavs"] = std::move(uavs);
  Json silent = Json::array();
  for (const auto& [uav, epochs] : r.silent) silent.push_back(Json{{"id", uav}, {"epochs", epochs}});
  j["silent"] = std::move(silent);
  j["warnings"] = r.warnings;
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

std::string write_bye_reply(const SessionCounters& c) {
  Json j = with_version("bye");
  j["epochs"] = c.epochs;
  j["errors"] = c.errors;
  j["duplicates"] = c.duplicates;
  j["out_of_order"] = c.out_of_order;
  j["missed_epochs"] = c.missed_epochs;
  j["dropped_readings"] = c.dropped_readings;
  j["silent_uav_epochs"] = c.silent_uav_epochs;
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

std::string write_error_reply(const std::string& error) {
  Json j = with_version("error");
  j["error"] = error;
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

}  // namespace skein
