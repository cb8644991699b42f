#include "skein/io/protocol.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <simdjson.h>
#include <string_view>
#include <type_traits>

#include "skein/core/error.h"

namespace skein {
namespace {

// Requests are read with simdjson's DOM parser (a swarm's epoch is a megabyte of readings, which
// it parses about ten times faster than nlohmann's); replies are written with nlohmann.
using Element = simdjson::dom::element;
using Type = simdjson::dom::element_type;

bool is_number(Element v) { return v.type() == Type::INT64 || v.type() == Type::UINT64 || v.type() == Type::DOUBLE; }
bool is_integer(Element v) { return v.type() == Type::INT64 || v.type() == Type::UINT64; }

/// A value's JSON type as an error message names it.
const char* type_name(Element v) {
  switch (v.type()) {
    case Type::ARRAY: return "array";
    case Type::OBJECT: return "object";
    case Type::STRING: return "string";
    case Type::BOOL: return "boolean";
    case Type::NULL_VALUE: return "null";
    default: return "number";
  }
}

/// A value as an error message quotes it: its JSON text, cut after 40 characters.
std::string shown(Element v) {
  std::string text = simdjson::minify(v);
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

/// A field's key for an error: a string, or a callable that makes it, called only then (a large
/// swarm's epoch holds tens of thousands of rows, and the keys of valid ones are never needed).
template <class Key>
std::string key_of(const Key& key) {
  if constexpr (std::is_invocable_v<const Key&>) {
    return key();
  } else {
    return std::string(key);
  }
}

template <class Key>
int integer(Element v, const std::string& source, const Key& key, long long lo, long long hi) {
  if (!is_integer(v))
    bad(source, key_of(key), fmt::format("expected an integer, got {}", is_number(v) ? shown(v) : type_name(v)));
  // UINT64 holds only values above INT64's range.
  const long long x = v.type() == Type::UINT64 ? hi + 1 : v.get_int64().value_unsafe();
  if (x < lo || x > hi) bad(source, key_of(key), fmt::format("expected an integer in [{}, {}], got {}", lo, hi, shown(v)));
  return static_cast<int>(x);
}

template <class Key>
double finite_number(Element v, const std::string& source, const Key& key) {
  if (!is_number(v)) bad(source, key_of(key), fmt::format("expected a number, got {}", type_name(v)));
  const double x = v.get_double().value_unsafe();
  if (!std::isfinite(x)) bad(source, key_of(key), fmt::format("expected a finite number, got {}", shown(v)));
  return x;
}

/// The entries of an array of at most N entries (N + 1 when longer: the caller refuses it), or
/// -1 when `v` is not an array.
template <std::size_t N>
int entries(Element v, std::array<Element, N + 1>& out) {
  if (v.type() != Type::ARRAY) return -1;
  int n = 0;
  const simdjson::dom::array array = v.get_array().value_unsafe();  // a copy: the result is a temporary
  for (Element e : array) {
    if (n == static_cast<int>(N) + 1) break;
    out[static_cast<std::size_t>(n++)] = e;
  }
  return n;
}

/// How an error names a value that is not a short array: its entries counted, or its type.
std::string array_shape(Element v) {
  return v.type() == Type::ARRAY ? fmt::format("{} entries", v.get_array().value_unsafe().size()) : type_name(v);
}

Vec vector_of(Element v, int dimension, const std::string& source, const std::string& key) {
  std::array<Element, 4> e;
  if (entries<3>(v, e) != dimension)
    bad(source, key, fmt::format("expected an array of {} numbers, got {}", dimension, array_shape(v)));
  Vec out(dimension);
  for (int d = 0; d < dimension; ++d)
    out[d] = finite_number(e[static_cast<std::size_t>(d)], source, [&] { return fmt::format("{}[{}]", key, d); });
  return out;
}

constexpr const char* kReadingFields[] = {"i", "j", "kind", "value", "los", "sigma", "t_s"};

/// Row `index` of an epoch's readings into `r` and, when the row gives one, its own time into
/// `t_s` (NaN: none); its key ("readings[4].kind") is made only for an error.
void reading_of(Element row, const std::string& source, std::size_t index, Reading& r, double& t_s) {
  auto key = [&] { return fmt::format("readings[{}]", index); };
  std::array<Element, 8> e;
  const int size = entries<7>(row, e);
  if (size < 4 || size > 7)
    bad(source, key(),
        fmt::format("expected a row [i, j, kind, value, los, sigma, t_s] (los, sigma and t_s optional), got {}",
                    array_shape(row)));
  auto field = [&](int f) { return fmt::format("{}.{}", key(), kReadingFields[f]); };
  r = Reading{};
  // Ids outside 0..N are the conversion's to report; only an integer is required here.
  const long long wide = std::numeric_limits<int>::max();
  r.i = integer(e[0], source, [&] { return field(0); }, -wide, wide);
  r.j = integer(e[1], source, [&] { return field(1); }, -wide, wide);
  if (e[2].type() != Type::STRING) bad(source, field(2), fmt::format("expected a kind name, got {}", type_name(e[2])));
  const std::optional<ReadingKind> kind = parse_reading_kind(e[2].get_string().value_unsafe());
  if (!kind) bad(source, field(2), fmt::format("expected one of {}, got {}", reading_kind_names(), shown(e[2])));
  r.kind = *kind;
  if (e[3].type() == Type::NULL_VALUE) {
    r.value = std::numeric_limits<double>::quiet_NaN();  // JSON writes a NaN as null
  } else if (is_number(e[3])) {
    r.value = e[3].get_double().value_unsafe();
  } else {
    bad(source, field(3), fmt::format("expected a number (null for NaN), got {}", type_name(e[3])));
  }
  if (size >= 5 && e[4].type() != Type::NULL_VALUE) {
    const Element los = e[4];
    const std::string_view text = los.type() == Type::STRING ? los.get_string().value_unsafe() : std::string_view();
    if (los.type() == Type::BOOL) {
      r.los = los.get_bool().value_unsafe();
    } else if (text == "los" || text == "nlos") {
      r.los = text == "los";
    } else {
      bad(source, field(4), fmt::format("expected true, false, \"los\", \"nlos\" or null, got {}", shown(los)));
    }
  }
  if (size >= 6 && e[5].type() != Type::NULL_VALUE) {  // its domain is the conversion's to check
    if (!is_number(e[5])) bad(source, field(5), fmt::format("expected a number [m] or null, got {}", type_name(e[5])));
    r.sigma = e[5].get_double().value_unsafe();
  }
  t_s = std::numeric_limits<double>::quiet_NaN();
  if (size == 7 && e[6].type() != Type::NULL_VALUE) t_s = finite_number(e[6], source, [&] { return field(6); });
}

/// The value of `key` in `object`, if present.
std::optional<Element> member(simdjson::dom::object object, std::string_view key) {
  Element v;
  if (object.at_key(key).get(v) != simdjson::SUCCESS) return std::nullopt;
  return v;
}

/// The value of a required `key`; its absence is an error (`missing (what)`).
Element required(simdjson::dom::object object, std::string_view key, const std::string& source, const char* what) {
  const std::optional<Element> v = member(object, key);
  if (!v) bad(source, std::string(key), fmt::format("missing ({})", what));
  return *v;
}

/// Refuses a key given twice in `object` (simdjson keeps them all; a message must not).
void refuse_repeated_keys(simdjson::dom::object object, const std::string& source, const std::string& prefix) {
  std::vector<std::string_view> keys;
  for (const auto field : object) {
    if (std::find(keys.begin(), keys.end(), field.key) != keys.end())
      bad(source, prefix + std::string(field.key), "given twice");
    keys.push_back(field.key);
  }
}

void pose_readings(Element pose, int dimension, const std::string& source, std::vector<Reading>& out) {
  if (pose.type() != Type::OBJECT) bad(source, "pose", fmt::format("expected an object, got {}", type_name(pose)));
  const simdjson::dom::object object = pose.get_object().value_unsafe();
  refuse_repeated_keys(object, source, "pose.");
  const std::vector<std::string> axes = dimension == 3 ? std::vector<std::string>{"origin", "axis_x", "axis_y"}
                                                       : std::vector<std::string>{"origin", "axis_x"};
  for (const auto field : object)
    if (std::find(axes.begin(), axes.end(), field.key) == axes.end())
      bad(source, "pose." + std::string(field.key), fmt::format("unknown key; expected {}", fmt::join(axes, ", ")));
  const ReadingKind first[] = {ReadingKind::origin_x_m, ReadingKind::axis_x_x, ReadingKind::axis_y_x};
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const std::optional<Element> axis = member(object, axes[a]);
    if (!axis) bad(source, "pose." + axes[a], "missing");
    const Vec v = vector_of(*axis, dimension, source, "pose." + axes[a]);
    // origin_x_m, origin_y_m, origin_z_m (and the axes alike) are consecutive kinds.
    for (int d = 0; d < dimension; ++d)
      out.push_back({0, 0, static_cast<ReadingKind>(static_cast<int>(first[a]) + d), v[d], std::nullopt, std::nullopt});
  }
}

void proximity_rows(Element p, int dimension, int uav_count, const std::string& source, std::vector<ProximityRow>& out) {
  const char* z = dimension == 3 ? ", z" : "";
  if (p.type() != Type::ARRAY)
    bad(source, "proximity", fmt::format("expected an array of [id, x, y{}] rows, got {}", z, type_name(p)));
  std::vector<char> seen(static_cast<std::size_t>(uav_count) + 1, 0);
  const simdjson::dom::array rows = p.get_array().value_unsafe();
  for (Element row : rows) {
    // Its keys ("proximity[3].id") are made only for an error, as a reading row's.
    const std::size_t r = out.size();
    auto key = [&](const std::string& field) { return fmt::format("proximity[{}]{}", r, field); };
    std::array<Element, 5> e;
    if (entries<4>(row, e) != dimension + 1)
      bad(source, key(""), fmt::format("expected a row [id, x, y{}], got {}", z, array_shape(row)));
    ProximityRow pr;
    pr.id = integer(e[0], source, [&] { return key(".id"); }, 0, uav_count);
    if (seen[static_cast<std::size_t>(pr.id)]) bad(source, key(".id"), fmt::format("node {} given twice", pr.id));
    seen[static_cast<std::size_t>(pr.id)] = 1;
    pr.position.resize(dimension);
    for (int d = 0; d < dimension; ++d)
      pr.position[d] = finite_number(e[static_cast<std::size_t>(d) + 1], source,
                                     [&] { return key(fmt::format("[{}]", d + 1)); });
    out.push_back(std::move(pr));
  }
}

constexpr const char* kEpochKeys[] = {"skein", "type", "k", "t_s", "readings", "pose", "user_motion", "proximity"};

EpochMessage epoch_of(simdjson::dom::object m, int dimension, int uav_count) {
  EpochMessage e;
  e.k = integer(required(m, "k", "message", "the epoch's index, an integer ≥ 0"), "message", "k", 0,
                std::numeric_limits<int>::max());
  const std::string source = message_source(e.k);
  for (const auto field : m)
    if (std::find(std::begin(kEpochKeys), std::end(kEpochKeys), field.key) == std::end(kEpochKeys))
      bad(source, std::string(field.key), fmt::format("unknown key; expected {}", fmt::join(kEpochKeys, ", ")));
  e.t_s = finite_number(required(m, "t_s", source, "the epoch's time [s]"), source, "t_s");
  const Element rows = required(m, "readings", source, "an array of [i, j, kind, value, los, sigma] rows");
  if (rows.type() != Type::ARRAY) bad(source, "readings", fmt::format("expected an array, got {}", type_name(rows)));
  const simdjson::dom::array array = rows.get_array().value_unsafe();
  e.readings.resize(array.size());
  std::size_t index = 0;
  double t = 0.0;
  for (Element row : array) {
    reading_of(row, source, index, e.readings[index], t);
    if (!std::isnan(t)) {
      if (e.times.empty()) e.times.assign(array.size(), e.t_s);
      e.times[index] = t;
    }
    ++index;
  }
  e.reading_rows = e.readings.size();
  if (const auto pose = member(m, "pose")) pose_readings(*pose, dimension, source, e.readings);
  if (!e.times.empty()) e.times.resize(e.readings.size(), e.t_s);
  if (const auto motion = member(m, "user_motion")) e.user_motion = vector_of(*motion, dimension, source, "user_motion");
  if (const auto p = member(m, "proximity")) proximity_rows(*p, dimension, uav_count, source, e.proximity);
  return e;
}


using Json = nlohmann::json;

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
  thread_local simdjson::dom::parser parser;  // its buffers kept for the next message
  Element root;
  if (const auto error = parser.parse(text.data(), text.size()).get(root))
    bad("message", "", fmt::format("expected a JSON object (not valid JSON): {}", simdjson::error_message(error)));
  if (root.type() != Type::OBJECT) bad("message", "", fmt::format("expected a JSON object, got {}", type_name(root)));
  const simdjson::dom::object m = root.get_object().value_unsafe();
  refuse_repeated_keys(m, "message", "");
  const Element version = required(m, "skein", "message", fmt::format("the protocol version, {}", kProtocolVersion).c_str());
  if (!is_number(version) || version.get_double().value_unsafe() != kProtocolVersion)
    bad("message", "skein", fmt::format("unsupported version {}; expected {}", shown(version), kProtocolVersion));
  const Element type = required(m, "type", "message", "hello, epoch or bye");
  const std::string_view name = type.type() == Type::STRING ? type.get_string().value_unsafe() : std::string_view();
  Message out;
  if (name == "hello") {
    out.type = MessageType::hello;
  } else if (name == "bye") {
    out.type = MessageType::bye;
  } else if (name == "epoch") {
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
  for (std::size_t n = 0; n < m.readings.size(); ++n) {
    const Reading& r = m.readings[n];
    Json row{r.i, r.j, to_string(r.kind), std::isfinite(r.value) ? Json(r.value) : Json(nullptr)};
    row.push_back(r.los ? Json(*r.los) : Json(nullptr));
    const bool timed = n < m.times.size();
    if (r.sigma || timed) row.push_back(r.sigma && std::isfinite(*r.sigma) ? Json(*r.sigma) : Json(nullptr));
    if (timed) row.push_back(m.times[n]);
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
  j["mirror_margin"] = std::isnan(r.mirror_margin) ? Json(nullptr) : Json(r.mirror_margin);
  j["ambiguous"] = r.ambiguous;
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
