// Scenario files: YAML, version 1 (docs/scenario-format.md). See skein/io/scenario.h for the contract.
//
// The reader is strict by construction: every map is checked against its list of allowed
// keys before any value is read, every scalar is converted through one helper that knows
// the expected type, unit and range, and every error names the file, the full key path
// (`sensing.ranging.sigma_sh_db`, `uavs.start[3]`, `obstacles[1].min`) and what was
// expected, plus the YAML line when one is known. Cross-field rules (coincident positions,
// positions inside obstacles, target count, the size of the measurement graph, then
// validate_navigation) run after the whole file has been read; each looks for the first
// violation through a grid or a box hierarchy (io/proximity.h), never through all pairs.
//
// yaml-cpp 0.7's LoadAll loops for ever on a document its parser does not consume (a lone
// `,`: each pass yields an empty document at the same place); the documents are therefore
// counted first through the event parser, a pass that consumes nothing being a syntax error.
#include "skein/io/scenario.h"

#include <yaml-cpp/anchor.h>
#include <yaml-cpp/emitterstyle.h>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "io/proximity.h"
#include "io/yaml_document.h"
#include "skein/core/frame.h"

namespace skein {

// ---------------------------------------------------------------------------------------
// Enumerations.

const char* to_string(EstimatorKind e) {
  switch (e) {
    case EstimatorKind::paper: return "paper";
    case EstimatorKind::ml: return "ml";
    case EstimatorKind::ekf: return "ekf";
    case EstimatorKind::smoother: return "smoother";
  }
  return "?";
}

namespace {

/// Exact-spelling lookup of `s` among the values of an enumeration; throws InputError
/// listing the accepted spellings.
template <typename Enum, typename Values>
Enum parse_enum_of(const std::string& s, const Values& values, const std::string& file, const std::string& key) {
  std::string accepted;
  for (Enum v : values) {
    if (s == to_string(v)) return v;
    if (!accepted.empty()) accepted += '|';
    accepted += to_string(v);
  }
  throw InputError(file, key, fmt::format("expected one of {}, got \"{}\"", accepted, s));
}
template <typename Enum>
Enum parse_enum(const std::string& s, std::initializer_list<Enum> values, const std::string& file,
                const std::string& key) {
  return parse_enum_of<Enum>(s, values, file, key);
}

}  // namespace

SensingModel parse_sensing_model(const std::string& s, const std::string& file, const std::string& key) {
  return parse_enum(s, {SensingModel::ranging, SensingModel::bearing, SensingModel::hybrid}, file, key);
}

RangingNoise parse_ranging_noise(const std::string& s, const std::string& file, const std::string& key) {
  return parse_enum_of<RangingNoise>(s, kRangingNoises, file, key);
}

ControlPolicy parse_control_policy(const std::string& s, const std::string& file, const std::string& key) {
  return parse_enum(s, {ControlPolicy::paper, ControlPolicy::guarded}, file, key);
}

EstimatorKind parse_estimator(const std::string& s, const std::string& file, const std::string& key) {
  for (EstimatorKind e : {EstimatorKind::paper, EstimatorKind::ml, EstimatorKind::ekf, EstimatorKind::smoother})
    if (s == to_string(e)) return e;
  if (s == "crlb") return EstimatorKind::paper;  // the version-1 name of the paper's model
  throw InputError(file, key,
                   fmt::format("expected one of paper|ml|ekf|smoother (or crlb, an alias of paper), got \"{}\"", s));
}

// ---------------------------------------------------------------------------------------
// Geometry helpers.

Points Scenario::with_user(const Points& positions) const {
  // A default-constructed Scenario has an empty `user`: it counts as the origin.
  const Vec u = user.size() == 0 ? Vec::Zero(positions.rows()) : user;
  if (u.size() != positions.rows()) {
    throw std::invalid_argument(fmt::format("Scenario::with_user: positions have {} rows, the user has {}",
                                            positions.rows(), u.size()));
  }
  Points out(positions.rows(), positions.cols() + 1);
  out.col(0) = u;
  out.rightCols(positions.cols()) = positions;
  return out;
}

Points circle_formation(const Vec& center, double radius, int count) {
  if (center.size() < 2) {
    throw std::invalid_argument("circle_formation: the center needs at least 2 coordinates");
  }
  if (count < 0) throw std::invalid_argument("circle_formation: negative count");
  Points out(center.size(), count);
  for (int i = 0; i < count; ++i) {
    const double angle = 2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(count);
    out.col(i) = center;
    out(0, i) += radius * std::cos(angle);
    out(1, i) += radius * std::sin(angle);
  }
  return out;
}

Vec UserPath::at(double t) const {
  if (waypoints.empty()) return {};
  double left = std::max(0.0, t) * speed_mps;
  for (std::size_t k = 0; k + 1 < waypoints.size(); ++k) {
    const Vec leg = waypoints[k + 1] - waypoints[k];
    const double length = leg.norm();
    if (left <= length) return length > 0.0 ? Vec(waypoints[k] + (left / length) * leg) : waypoints[k];
    left -= length;
  }
  return waypoints.back();
}

Points grid_formation(const Vec& center, double spacing, int count, int columns, int rows) {
  const Eigen::Index dim = center.size();
  if (dim < 2 || count < 0 || !(spacing > 0.0)) throw std::invalid_argument("grid_formation: bad arguments");
  const double root = dim == 3 ? std::cbrt(static_cast<double>(count)) : std::sqrt(static_cast<double>(count));
  if (columns <= 0) columns = std::max(1, static_cast<int>(std::ceil(root - 1e-9)));
  if (rows <= 0) rows = dim == 3 ? columns : std::numeric_limits<int>::max();
  Points out(dim, count);
  for (int k = 0; k < count; ++k) {
    out.col(k) = center;
    out(0, k) += spacing * (1 + (k / columns) % rows);
    out(1, k) += spacing * (k % columns);
    if (dim == 3) out(2, k) += spacing * (k / columns / rows);
  }
  return out;
}

Points sphere_formation(const Vec& center, double radius, int count) {
  if (center.size() != 3 || count < 0) throw std::invalid_argument("sphere_formation: needs a 3-D center");
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  Points out(3, count);
  for (int k = 0; k < count; ++k) {
    const double polar = count > 1 ? std::numbers::pi * k / (count - 1) : 0.0;
    const double azimuth = golden * k;
    out.col(k) = center;
    out(0, k) += radius * std::cos(polar);
    out(1, k) += radius * std::sin(polar) * std::cos(azimuth);
    out(2, k) += radius * std::sin(polar) * std::sin(azimuth);
  }
  return out;
}

Points helix_formation(const Vec& center, double radius, double pitch, double turns, int count) {
  if (center.size() != 3 || count < 0) throw std::invalid_argument("helix_formation: needs a 3-D center");
  Points out(3, count);
  for (int k = 0; k < count; ++k) {
    const double a = count > 0 ? 2.0 * std::numbers::pi * turns * k / count : 0.0;
    out.col(k) = center;
    out(0, k) += radius * std::cos(a);
    out(1, k) += radius * std::sin(a);
    out(2, k) += pitch * a / (2.0 * std::numbers::pi);
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// The reader.

namespace {

using Keys = std::initializer_list<std::string_view>;

using io::kCoincidenceTolerance;
constexpr long long kMaxUavs = 100'000;         // guards against a typo allocating gigabytes
constexpr double kDefaultTargetRadius = 45.0;   // [m], docs/scenario-format.md

std::string child_key(const std::string& parent, std::string_view name) {
  return parent.empty() ? std::string(name) : fmt::format("{}.{}", parent, name);
}

std::string index_key(const std::string& parent, std::size_t i) { return fmt::format("{}[{}]", parent, i); }

std::string join(Keys keys, std::string_view separator = ", ") {
  std::string out;
  for (std::string_view k : keys) {
    if (!out.empty()) out += separator;
    out += k;
  }
  return out;
}

/// What a node is, for "expected X, got Y" messages.
std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "an empty value (null)";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Map: return "a map";
    case YAML::NodeType::Scalar:
      return n.Tag() == "!" ? fmt::format("the quoted string \"{}\"", n.Scalar())
                            : fmt::format("\"{}\"", n.Scalar());
    case YAML::NodeType::Undefined: break;
  }
  return "nothing";
}

std::string format_vec(const Vec& v) {
  std::string out = "(";
  for (Eigen::Index k = 0; k < v.size(); ++k) out += fmt::format("{}{}", k ? ", " : "", v[k]);
  return out + ")";
}

std::string format_box(const Box& b) {
  std::string out;
  for (Eigen::Index k = 0; k < b.min.size(); ++k) out += fmt::format("{}[{}, {}]", k ? "×" : "", b.min[k], b.max[k]);
  return out;
}

/// Levenshtein distance, for "did you mean" hints on misspelt keys.
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

/// " (did you mean `x`?)" when one allowed key is close to `name`, else "".
std::string suggestion(std::string_view name, Keys allowed) {
  std::string_view best;
  std::size_t best_distance = std::numeric_limits<std::size_t>::max();
  for (std::string_view k : allowed) {
    const bool prefix = !name.empty() && (k.starts_with(name) || name.starts_with(k));
    const std::size_t d = prefix ? 1 : edit_distance(name, k);
    if (d < best_distance) {
      best_distance = d;
      best = k;
    }
  }
  const std::size_t limit = std::max<std::size_t>(2, name.size() / 3);
  return best_distance <= limit ? fmt::format(" (did you mean `{}`?)", best) : std::string();
}

/// ‖a − b‖ for two D-vectors [m]. A plain loop: GCC 12 reports a false "maybe
/// uninitialized" inside Eigen's AVX-512 reduction for short dynamic columns.
template <typename A, typename B>
double distance(const A& a, const B& b) {
  double sum = 0.0;
  for (Eigen::Index k = 0; k < a.size(); ++k) sum += (a[k] - b[k]) * (a[k] - b[k]);
  return std::sqrt(sum);
}

/// A set of positions read from `uavs.start` or `uavs.target`, with where each came from.
struct Formation {
  Points points;
  std::vector<YAML::Mark> marks;  ///< per column: the list item, or the generator map
  std::string origin;             ///< "" for an explicit list, else where the circle came from
};

/// UAV k + 1 and UAV 1 of `f` trade places (uavs.reference), with where each came from.
void swap_with_first(Formation& f, int k) {
  f.points.col(0).swap(f.points.col(k));
  std::swap(f.marks[0], f.marks[static_cast<std::size_t>(k)]);
}

/// D × N targets turned about the origin into the frame they define (UAV 1's on +x; in 3-D
/// UAV 2's in the xy-plane). False, the targets unchanged, when that frame is undefined.
bool turn_into_frame(Points& target) {
  const int dim = static_cast<int>(target.rows());
  Points with_origin(dim, target.cols() + 1);
  with_origin << Vec::Zero(dim), target;
  const auto frame = relative_frame(with_origin);
  if (!frame) return false;
  target = frame->to_relative(with_origin).rightCols(target.cols());
  return true;
}

/// Reads one scenario document. Holds only the source name; every error goes through fail().
class Reader {
 public:
  explicit Reader(std::string source, ScenarioUse use = ScenarioUse::flight) : source_(std::move(source)), use_(use) {}

  Scenario read(const YAML::Node& root) const;

 private:
  /// uavs.start and uavs.target as listed, and the list index of the UAV numbered 1.
  struct Lists {
    Formation start, target;
    int reference = 0;
    bool automatic = false;  ///< `reference: auto`: the lists' order kept (resolve_reference)
    bool launch = true;      ///< start is a launch formation (not replay's uavs.count)
  };

  [[noreturn]] void fail(const YAML::Mark& mark, const std::string& key, const std::string& message) const {
    if (mark.is_null()) throw InputError(source_, key, message);
    throw InputError(source_, key, fmt::format("{} (line {})", message, mark.line + 1));
  }
  [[noreturn]] void fail(const YAML::Node& at, const std::string& key, const std::string& message) const {
    // yaml-cpp marks an empty (null) value at the token after it: leave such lines out.
    fail(at.IsDefined() && !at.IsNull() ? at.Mark() : YAML::Mark::null_mark(), key, message);
  }

  /// Requires a map whose keys are all in `allowed`, scalar and unique.
  void check_map(const YAML::Node& n, const std::string& key, Keys allowed, std::string_view what) const;
  /// A finite number; `what` reads like "a number in m/s".
  double number(const YAML::Node& n, const std::string& key, std::string_view what) const;
  double positive(const YAML::Node& n, const std::string& key, std::string_view what) const;
  double non_negative(const YAML::Node& n, const std::string& key, std::string_view what) const;
  /// An integer in [lo, hi]; 1.5 or "1" are type errors, 1e3 is 1000. `what` overrides the
  /// description of the expected value ("an integer in [lo, hi]") in messages.
  long long integer(const YAML::Node& n, const std::string& key, long long lo, long long hi,
                    std::string_view what = {}) const;
  std::uint64_t seed(const YAML::Node& n, const std::string& key) const;
  std::string text(const YAML::Node& n, const std::string& key, std::string_view what) const;
  Vec position(const YAML::Node& n, const std::string& key, int dim, const std::string& who) const;

  std::vector<Box> obstacles(const YAML::Node& n, int dim) const;
  Formation formation(const YAML::Node& n, const std::string& key, int dim, const Vec& user,
                      bool is_start, int uav_count) const;
  Formation listed(const YAML::Node& n, const std::string& key, int dim, bool is_start, int uav_count) const;
  /// A generator's shape (circle, grid, sphere, helix), its keys checked for that shape.
  std::string generator_shape(const YAML::Node& n, const std::string& key, int dim, std::string_view role) const;
  /// A start generator's count; a target generator's, when given, equal to the start's.
  int generator_count(const YAML::Node& n, const std::string& key, bool is_start, int uav_count) const;
  Points generated(const YAML::Node& n, const std::string& key, const std::string& kind, int dim, const Vec& user,
                   int count) const;
  Lists counted(const YAML::Node& uavs, int dim) const;
  void sensing(const YAML::Node& n, Sensing& out, int uav_count) const;
  void ranging(const YAML::Node& n, RangingParams& out, int uav_count) const;
  void ranging_noise(const YAML::Node& n, RangingParams& out) const;
  std::vector<double> offsets(const YAML::Node& n, const std::string& key, int uav_count) const;
  void control(const YAML::Node& n, ControlParams& out) const;
  void simulation(const YAML::Node& n, SimulationParams& out) const;
  void header(const YAML::Node& root, Scenario& s) const;   ///< version, name, dimension
  void user(const YAML::Node& n, Scenario& s) const;        ///< a static or a walking user
  Lists lists(const YAML::Node& uavs, int dim, const Vec& user) const;
  /// The walk slower than the swarm and clear of the boxes; the user outside every box.
  void check_user(const YAML::Node& root, const Scenario& s) const;
  /// The lists' positions apart, clear of the user and of the boxes; the UAV numbered 1 first.
  void check_lists(Lists& l, const Scenario& s, const YAML::Node& uavs) const;

  /// uavs.reference: UAV k + 1 of the lists numbered 1 (its start and target swap places with
  /// UAV 1's), the targets turned about the origin into the frame it defines (its target on +x;
  /// in 3-D UAV 2's in the xy-plane). The formation keeps its shape.
  void number_first(Formation& start, Formation& target, int k, const YAML::Node& key) const;
  void check_coordinates(const Formation& f, const std::string& key, std::string_view what) const;
  void check_link_memory(const Scenario& s, const Points& start, const YAML::Node& sensing) const;
  void check_distinct(const Formation& f, const std::string& key, std::string_view what) const;
  void check_clear_of_user(const Formation& f, const std::string& key, const Vec& user,
                           std::string_view what) const;
  void check_outside(const Formation& f, const std::string& key, const std::vector<Box>& boxes,
                     std::string_view what) const;

  std::string source_;
  ScenarioUse use_;
};

void Reader::check_map(const YAML::Node& n, const std::string& key, Keys allowed, std::string_view what) const {
  if (!n.IsMap()) fail(n, key, fmt::format("expected {} (a map with keys {}), got {}", what, join(allowed), describe(n)));
  std::set<std::string> seen;
  for (const auto& entry : n) {  // yaml-cpp iterators yield pairs by value: copy the key node
    const YAML::Node k = entry.first;
    if (!k.IsScalar()) fail(k, key, fmt::format("expected scalar keys in {}, got {} as a key", what, describe(k)));
    const std::string& name = k.Scalar();
    const std::string path = child_key(key, name);
    if (std::find(allowed.begin(), allowed.end(), name) == allowed.end()) {
      fail(k, path, fmt::format("unknown key `{}` in {}{}; allowed keys: {}", name, what, suggestion(name, allowed),
                                join(allowed)));
    }
    if (!seen.insert(name).second) fail(k, path, fmt::format("duplicate key `{}` in {}", name, what));
  }
}

double Reader::number(const YAML::Node& n, const std::string& key, std::string_view what) const {
  if (!n.IsScalar() || n.Tag() == "!") fail(n, key, fmt::format("expected {}, got {}", what, describe(n)));
  double v = 0.0;
  try {
    v = n.as<double>();
  } catch (const YAML::BadConversion&) {
    fail(n, key, fmt::format("expected {}, got {}", what, describe(n)));
  }
  if (!std::isfinite(v)) fail(n, key, fmt::format("expected {}, got {}: numbers must be finite", what, n.Scalar()));
  return v;
}

double Reader::positive(const YAML::Node& n, const std::string& key, std::string_view what) const {
  const double v = number(n, key, what);
  if (!(v > 0.0)) fail(n, key, fmt::format("expected {} greater than 0, got {}", what, n.Scalar()));
  return v;
}

double Reader::non_negative(const YAML::Node& n, const std::string& key, std::string_view what) const {
  const double v = number(n, key, what);
  if (v < 0.0) fail(n, key, fmt::format("expected {} ≥ 0, got {}", what, n.Scalar()));
  return v;
}

long long Reader::integer(const YAML::Node& n, const std::string& key, long long lo, long long hi,
                          std::string_view what) const {
  const auto range = [&] {
    if (!what.empty()) return std::string(what);
    return hi == std::numeric_limits<long long>::max() ? fmt::format("an integer ≥ {}", lo)
                                                       : fmt::format("an integer in [{}, {}]", lo, hi);
  };
  if (!n.IsScalar() || n.Tag() == "!") fail(n, key, fmt::format("expected {}, got {}", range(), describe(n)));
  long long v = 0;
  try {
    v = n.as<long long>();
  } catch (const YAML::BadConversion&) {
    // Not an integer literal: accept an integral floating-point literal such as 1e3.
    double d = std::numeric_limits<double>::quiet_NaN();
    try {
      d = n.as<double>();
    } catch (const YAML::BadConversion&) {
      fail(n, key, fmt::format("expected {}, got {}", range(), describe(n)));
    }
    if (!std::isfinite(d) || d != std::floor(d) || std::fabs(d) > 9.0e15) {
      fail(n, key, fmt::format("expected {}, got {} (not an integer)", range(), n.Scalar()));
    }
    v = static_cast<long long>(d);
  }
  if (v < lo || v > hi) fail(n, key, fmt::format("expected {}, got {}", range(), n.Scalar()));
  return v;
}

std::uint64_t Reader::seed(const YAML::Node& n, const std::string& key) const {
  // Values above 2^63 − 1 are valid seeds: try the unsigned conversion first (it rejects a
  // leading minus sign), then fall back to the signed reader for its error messages.
  if (n.IsScalar() && n.Tag() != "!") {
    try {
      return n.as<std::uint64_t>();
    } catch (const YAML::BadConversion&) {
    }
  }
  return static_cast<std::uint64_t>(integer(n, key, 0, std::numeric_limits<long long>::max()));
}

std::string Reader::text(const YAML::Node& n, const std::string& key, std::string_view what) const {
  if (!n.IsScalar()) fail(n, key, fmt::format("expected {}, got {}", what, describe(n)));
  return n.Scalar();
}

Vec Reader::position(const YAML::Node& n, const std::string& key, int dim, const std::string& who) const {
  const char* form = dim == 2 ? "[x, y]" : "[x, y, z]";
  if (!n.IsSequence()) fail(n, key, fmt::format("expected {} as a {}-vector {}, got {}", who, dim, form, describe(n)));
  if (n.size() != static_cast<std::size_t>(dim)) {
    fail(n, key, fmt::format("expected {} with {} coordinates {} (dimension {}), got {}", who, dim, form, dim, n.size()));
  }
  Vec v(dim);
  for (int k = 0; k < dim; ++k) {
    const YAML::Node c = n[static_cast<std::size_t>(k)];
    const std::string ck = index_key(key, static_cast<std::size_t>(k));
    v[k] = number(c, ck, fmt::format("a coordinate of {} in m", who));
    if (std::fabs(v[k]) > kMaxCoordinate) {
      fail(c, ck, fmt::format("expected a coordinate of {} within ±{:g} m, got {}", who, kMaxCoordinate, c.Scalar()));
    }
  }
  return v;
}

std::vector<Box> Reader::obstacles(const YAML::Node& n, int dim) const {
  const std::string key = "obstacles";
  if (!n.IsSequence()) {
    fail(n, key, fmt::format("expected a list of boxes [{{min: [..], max: [..]}}, ...] (use [] for none), got {}",
                             describe(n)));
  }
  std::vector<Box> boxes;
  for (std::size_t k = 0; k < n.size(); ++k) {
    const YAML::Node item = n[k];
    const std::string item_key = index_key(key, k);
    const std::string who = fmt::format("obstacle {}", k + 1);
    check_map(item, item_key, {"min", "max"}, fmt::format("{} (an axis-aligned box)", who));
    Box box;
    for (const char* corner : {"min", "max"}) {
      const YAML::Node c = item[corner];
      const std::string corner_key = child_key(item_key, corner);
      if (!c) fail(item, corner_key, fmt::format("required key missing: the {} corner of {}", corner, who));
      (std::string_view(corner) == "min" ? box.min : box.max) =
          position(c, corner_key, dim, fmt::format("the {} corner of {}", corner, who));
    }
    for (int a = 0; a < dim; ++a) {
      if (box.min[a] > box.max[a]) {
        fail(item, item_key,
             fmt::format("{} is inverted: min > max on axis {} ({} > {}); expected min ≤ max on every axis", who,
                         "xyz"[a], box.min[a], box.max[a]));
      }
    }
    boxes.push_back(std::move(box));
  }
  return boxes;
}

Formation Reader::listed(const YAML::Node& n, const std::string& key, int dim, bool is_start, int uav_count) const {
  const std::string_view role = is_start ? "start" : "target";
  const auto count = static_cast<long long>(n.size());
  if (is_start && count < 2) fail(n, key, fmt::format("expected at least 2 UAVs, got {}", count));
  if (is_start && count > kMaxUavs) fail(n, key, fmt::format("expected at most {} UAVs, got {}", kMaxUavs, count));
  if (!is_start && count != uav_count) {
    fail(n, key, fmt::format("expected {} target positions, one per UAV of uavs.start, got {}", uav_count, count));
  }
  Formation f;
  f.points.resize(dim, count);
  for (std::size_t i = 0; i < n.size(); ++i) {
    const YAML::Node item = n[i];
    f.points.col(static_cast<Eigen::Index>(i)) =
        position(item, index_key(key, i), dim, fmt::format("UAV {}'s {} position", i + 1, role));
    f.marks.push_back(item.Mark());
  }
  return f;
}

std::string Reader::generator_shape(const YAML::Node& n, const std::string& key, int dim, std::string_view role) const {
  const YAML::Node shape = n["shape"];
  if (!shape) fail(n, child_key(key, "shape"), "required key missing: the generator's shape (circle|grid|sphere|helix)");
  const std::string kind = text(shape, child_key(key, "shape"), "a shape");
  if (kind != "circle" && kind != "grid" && kind != "sphere" && kind != "helix") {
    fail(shape, child_key(key, "shape"), fmt::format("expected the shape circle, grid, sphere or helix, got \"{}\"", kind));
  }
  if ((kind == "sphere" || kind == "helix") && dim != 3) {
    fail(shape, child_key(key, "shape"), fmt::format("the {} generator needs dimension: 3, the scenario has {}", kind, dim));
  }
  if (kind == "circle" || kind == "sphere") {
    check_map(n, key, {"shape", "radius", "count"}, fmt::format("the {} generator ({})", role, kind));
  } else if (kind == "grid") {
    check_map(n, key, {"shape", "spacing", "count", "columns", "rows"}, fmt::format("the {} generator (grid)", role));
  } else {
    check_map(n, key, {"shape", "radius", "pitch", "turns", "count"}, fmt::format("the {} generator (helix)", role));
  }
  return kind;
}

int Reader::generator_count(const YAML::Node& n, const std::string& key, bool is_start, int uav_count) const {
  const YAML::Node count_node = n["count"];
  if (is_start) {
    if (!count_node) fail(n, child_key(key, "count"), "required key missing: the number of UAVs (an integer ≥ 3)");
    return static_cast<int>(integer(count_node, child_key(key, "count"), 2, kMaxUavs));
  }
  if (count_node) {
    const long long c = integer(count_node, child_key(key, "count"), 0, std::numeric_limits<long long>::max());
    if (c != uav_count) {
      fail(count_node, child_key(key, "count"),
           fmt::format("must equal the number of UAVs in uavs.start ({}) when given, got {}; a target generator has "
                       "one place per UAV, so count can be left out",
                       uav_count, c));
    }
  }
  return uav_count;
}

Points Reader::generated(const YAML::Node& n, const std::string& key, const std::string& kind, int dim, const Vec& user,
                         int count) const {
  auto required_positive = [&](const char* name, std::string_view what) {
    const YAML::Node v = n[name];
    if (!v) fail(n, child_key(key, name), fmt::format("required key missing: the {}'s {}", kind, what));
    return positive(v, child_key(key, name), what);
  };
  if (kind == "circle") return circle_formation(user, required_positive("radius", "radius in m"), count);
  if (kind == "sphere") return sphere_formation(user, required_positive("radius", "radius in m"), count);
  if (kind == "grid") {
    const double spacing = required_positive("spacing", "spacing in m");
    int columns = 0, rows = 0;
    if (const YAML::Node v = n["columns"]) columns = static_cast<int>(integer(v, child_key(key, "columns"), 1, kMaxUavs));
    if (const YAML::Node v = n["rows"]) {
      if (dim != 3) fail(v, child_key(key, "rows"), "rows sets the layers of a 3-D grid; a 2-D grid has columns only");
      rows = static_cast<int>(integer(v, child_key(key, "rows"), 1, kMaxUavs));
    }
    return grid_formation(user, spacing, count, columns, rows);
  }
  const double radius = required_positive("radius", "radius in m");
  const double pitch = required_positive("pitch", "rise per turn in m");
  double turns = 2.0;
  if (const YAML::Node v = n["turns"]) turns = positive(v, child_key(key, "turns"), "a number of turns");
  return helix_formation(user, radius, pitch, turns, count);
}

Formation Reader::formation(const YAML::Node& n, const std::string& key, int dim, const Vec& user, bool is_start,
                            int uav_count) const {
  if (n.IsSequence()) return listed(n, key, dim, is_start, uav_count);
  if (!n.IsMap()) {
    fail(n, key,
         fmt::format("expected a list of {}-vectors or a generator {{shape: circle|grid|sphere|helix, …{}}}, got {}", dim,
                     is_start ? ", count: N" : "", describe(n)));
  }
  const std::string_view role = is_start ? "start" : "target";
  const std::string kind = generator_shape(n, key, dim, role);
  const int count = generator_count(n, key, is_start, uav_count);
  Formation f;
  f.points = generated(n, key, kind, dim, user, count);
  f.marks.assign(static_cast<std::size_t>(count), n.Mark());
  f.origin = fmt::format("from the {} generator of {}", kind, key);
  check_coordinates(f, key, role);
  return f;
}

void Reader::sensing(const YAML::Node& n, Sensing& out, int uav_count) const {
  const std::string key = "sensing";
  check_map(n, key, {"model", "ranging", "bearing", "xi", "max_range_m"}, "the sensing section");
  if (const YAML::Node v = n["max_range_m"]) {
    out.max_range_m = positive(v, "sensing.max_range_m", "a sensing range in m (omit the key for unlimited range)");
  }
  if (const YAML::Node m = n["model"]) {
    out.model = parse_sensing_model(text(m, "sensing.model", "a sensing model (ranging|bearing|hybrid)"), source_,
                                    "sensing.model");
  }
  if (const YAML::Node r = n["ranging"]) ranging(r, out.ranging, uav_count);
  if (const YAML::Node b = n["bearing"]) {
    const std::string bk = "sensing.bearing";
    check_map(b, bk, {"sigma_deg"}, "the bearing parameters");
    if (const YAML::Node v = b["sigma_deg"]) {
      out.bearing.sigma_deg = positive(v, child_key(bk, "sigma_deg"), "a bearing standard deviation in degrees");
    }
  }
  if (const YAML::Node v = n["xi"]) {
    if (!v.IsScalar() || v.Tag() == "!") fail(v, "sensing.xi", fmt::format("expected 0 or 1, got {}", describe(v)));
    double d = 0.0;
    try {
      d = v.as<double>();
    } catch (const YAML::BadConversion&) {
      fail(v, "sensing.xi", fmt::format("expected 0 or 1, got {}", describe(v)));
    }
    if (d != 0.0 && d != 1.0) fail(v, "sensing.xi", fmt::format("expected 0 or 1, got {}", v.Scalar()));
    out.xi = d == 1.0 ? 1 : 0;
  }
}

/// `sensing.ranging`: the keys of its law (rss, the default, or additive), each checked.
void Reader::ranging(const YAML::Node& r, RangingParams& out, int uav_count) const {
  const std::string rk = "sensing.ranging";
  check_map(r, rk,
            {"law", "sigma_sh_db", "path_loss_exponent", "nlos_bias_db", "noise", "reference_power_dbm", "sigma_m",
             "sigma_per_m", "nlos_sigma_m", "offsets_m", "dof", "excess_probability", "excess_mean_m"},
            "the ranging parameters");
  if (const YAML::Node v = r["law"])
    out.law = parse_enum(text(v, child_key(rk, "law"), "a ranging law (rss|additive)"),
                         {RangingLaw::rss, RangingLaw::additive}, source_, child_key(rk, "law"));
  const bool rss = out.law == RangingLaw::rss;
  const std::vector<std::string> rss_keys{"sigma_sh_db", "path_loss_exponent", "nlos_bias_db", "reference_power_dbm"};
  const std::vector<std::string> additive_keys{"sigma_m", "sigma_per_m", "nlos_sigma_m", "offsets_m"};
  for (const std::string& k : rss ? additive_keys : rss_keys)
    if (r[k])
      fail(r[k], child_key(rk, k),
           fmt::format("a key of the {} law, but sensing.ranging.law is {} (its keys: {}, noise, dof)", rss ? "additive" : "rss",
                       to_string(out.law), fmt::join(rss ? rss_keys : additive_keys, ", ")));
  if (const YAML::Node v = r["sigma_sh_db"])
    out.sigma_sh_db = positive(v, child_key(rk, "sigma_sh_db"), "a shadowing standard deviation in dB");
  if (const YAML::Node v = r["path_loss_exponent"])
    out.path_loss_exponent = positive(v, child_key(rk, "path_loss_exponent"), "a path-loss exponent");
  if (const YAML::Node v = r["nlos_bias_db"])
    out.nlos_bias_db = non_negative(v, child_key(rk, "nlos_bias_db"), "an NLOS bias in dB");
  if (const YAML::Node v = r["reference_power_dbm"])
    out.reference_power_dbm = number(v, child_key(rk, "reference_power_dbm"), "a received power at 1 m in dBm");
  if (const YAML::Node v = r["sigma_m"])
    out.sigma_m = non_negative(v, child_key(rk, "sigma_m"), "a range standard deviation in m");
  if (const YAML::Node v = r["sigma_per_m"])
    out.sigma_per_m = non_negative(v, child_key(rk, "sigma_per_m"), "the standard deviation's growth per metre");
  if (const YAML::Node v = r["nlos_sigma_m"])
    out.nlos_sigma_m = non_negative(v, child_key(rk, "nlos_sigma_m"), "an NLOS range standard deviation in m");
  if (const YAML::Node v = r["offsets_m"]) out.offsets_m = offsets(v, child_key(rk, "offsets_m"), uav_count);
  ranging_noise(r, out);
  if (!rss && !(out.sigma_per_m > 0.0 || (out.sigma_m > 0.0 && out.nlos_sigma_m.value_or(out.sigma_m) > 0.0)))
    fail(r, child_key(rk, out.sigma_m > 0.0 ? "nlos_sigma_m" : "sigma_m"),
         "expected a spread σ(d) = sigma_m + sigma_per_m·d greater than 0 at every distance (LOS and NLOS)");
}

/// `sensing.ranging.noise` and its law's keys (dof; excess_probability, excess_mean_m).
void Reader::ranging_noise(const YAML::Node& r, RangingParams& out) const {
  const std::string rk = "sensing.ranging";
  const bool rss = out.law == RangingLaw::rss;
  if (const YAML::Node v = r["noise"]) {
    out.noise = parse_ranging_noise(text(v, child_key(rk, "noise"), "a noise law (gaussian|lognormal|student_t|excess)"),
                                    source_, child_key(rk, "noise"));
    if (!rss && out.noise == RangingNoise::lognormal)
      fail(v, child_key(rk, "noise"),
           "expected gaussian, student_t or excess under sensing.ranging.law additive (z = d + v in metres)");
    if (rss && out.noise == RangingNoise::excess)
      fail(v, child_key(rk, "noise"), "the excess law takes σ in metres: expected sensing.ranging.law additive");
  }
  if (const YAML::Node v = r["dof"]) {
    if (out.noise != RangingNoise::student_t)
      fail(v, child_key(rk, "dof"), "the Student-t law's degrees of freedom, but sensing.ranging.noise is not student_t");
    out.dof = positive(v, child_key(rk, "dof"), "the Student-t law's degrees of freedom ν");
  }
  const bool excess = out.noise == RangingNoise::excess;
  for (const char* k : {"excess_probability", "excess_mean_m"})
    if (const YAML::Node v = r[k]; v && !excess)
      fail(v, child_key(rk, k), "a key of the excess law, but sensing.ranging.noise is not excess");
  if (!excess) return;
  if (const YAML::Node v = r["excess_probability"]) {
    out.excess_probability = number(v, child_key(rk, "excess_probability"), "a probability in (0, 1)");
    if (!(out.excess_probability > 0.0 && out.excess_probability < 1.0))
      fail(v, child_key(rk, "excess_probability"), fmt::format("expected a probability in (0, 1), got {}", v.Scalar()));
  }
  if (const YAML::Node v = r["excess_mean_m"])
    out.excess_mean_m = positive(v, child_key(rk, "excess_mean_m"), "the mean positive excess in m");
  if (const YAML::Node v = r["sigma_per_m"]; v && out.sigma_per_m != 0.0)
    fail(v, child_key(rk, "sigma_per_m"), "expected 0 under the excess law (its σ is flat in distance)");
}

/// `sensing.ranging.offsets_m`: a map from node ids as listed (0 the user, k the k-th UAV of
/// the lists) to each radio's range offset in metres; the nodes it leaves out have none.
std::vector<double> Reader::offsets(const YAML::Node& n, const std::string& key, int uav_count) const {
  if (!n.IsMap())
    fail(n, key, fmt::format("expected a map from node ids (0 the user, 1..{} the UAVs as listed) to offsets in m, got {}",
                             uav_count, describe(n)));
  std::vector<double> out(static_cast<std::size_t>(uav_count) + 1, 0.0);
  std::vector<bool> given(out.size(), false);
  for (const auto& entry : n) {
    const long long id = integer(entry.first, key, 0, uav_count,
                                 fmt::format("a node id in [0, {}] (0 the user, the UAVs as listed)", uav_count));
    const std::string at = fmt::format("{}.{}", key, id);
    if (given[static_cast<std::size_t>(id)]) fail(entry.first, at, "node given twice");
    given[static_cast<std::size_t>(id)] = true;
    out[static_cast<std::size_t>(id)] = number(entry.second, at, "a range offset in m");
  }
  return out;
}

void Reader::control(const YAML::Node& n, ControlParams& out) const {
  const std::string key = "control";
  check_map(n, key, {"speed", "dt", "safety_distance", "obstacle_distance", "policy", "actuation_noise_m"},
            "the control section");
  if (const YAML::Node v = n["actuation_noise_m"]) {
    out.actuation_noise_m = non_negative(v, "control.actuation_noise_m", "an actuation error std in m per step");
  }
  if (const YAML::Node v = n["speed"]) out.speed = positive(v, "control.speed", "a speed in m/s");
  if (const YAML::Node v = n["dt"]) out.dt = positive(v, "control.dt", "a time step in s");
  if (const YAML::Node v = n["safety_distance"]) {
    out.safety_distance = positive(v, "control.safety_distance", "an inter-UAV safety distance in m");
  }
  if (const YAML::Node v = n["obstacle_distance"]) {
    out.obstacle_distance = positive(v, "control.obstacle_distance", "an obstacle distance in m");
  }
  if (const YAML::Node v = n["policy"]) {
    out.policy = parse_control_policy(text(v, "control.policy", "a control policy (paper|guarded)"), source_,
                                      "control.policy");
  }
}

void Reader::simulation(const YAML::Node& n, SimulationParams& out) const {
  const std::string key = "simulation";
  check_map(n, key, {"steps", "trials", "seed", "estimator", "bound", "launch_epochs"}, "the simulation section");
  constexpr long long int_max = std::numeric_limits<int>::max();
  if (const YAML::Node v = n["steps"]) out.steps = static_cast<int>(integer(v, "simulation.steps", 1, int_max));
  if (const YAML::Node v = n["trials"]) out.trials = static_cast<int>(integer(v, "simulation.trials", 1, int_max));
  if (const YAML::Node v = n["seed"]) out.seed = seed(v, "simulation.seed");
  if (const YAML::Node v = n["estimator"]) {
    out.estimator = parse_estimator(text(v, "simulation.estimator", "an estimator (paper|ml|ekf, or crlb for paper)"), source_,
                                    "simulation.estimator");
  }
  if (const YAML::Node v = n["bound"]) {
    const std::string b = text(v, "simulation.bound", "true or false");
    if (b != "true" && b != "false") fail(v, "simulation.bound", fmt::format("expected true or false, got '{}'", b));
    out.bound = b == "true";
  }
  if (const YAML::Node v = n["launch_epochs"])
    out.launch_epochs = static_cast<int>(integer(v, "simulation.launch_epochs", 0, int_max, "an epoch count ≥ 0"));
}

void Reader::check_coordinates(const Formation& f, const std::string& key, std::string_view what) const {
  const Points& p = f.points;
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (p.col(i).allFinite() && p.col(i).cwiseAbs().maxCoeff() <= kMaxCoordinate) continue;
    fail(f.marks[k], index_key(key, k),
         fmt::format("UAV {}'s {} position {}{} is {}; expected coordinates within ±{:g} m", i + 1, what,
                     format_vec(p.col(i)), f.origin.empty() ? std::string() : fmt::format(" ({})", f.origin),
                     p.col(i).allFinite() ? "too far out" : "not finite", kMaxCoordinate));
  }
}

void Reader::check_link_memory(const Scenario& s, const Points& start, const YAML::Node& sensing) const {
  // Every pair measures when no range is set or the range spans the start and the user.
  const Vec lo = start.rowwise().minCoeff().cwiseMin(s.user), hi = start.rowwise().maxCoeff().cwiseMax(s.user);
  const double span = (hi - lo).norm();
  const double n = static_cast<double>(start.cols() + 1);
  if (std::isfinite(s.sensing.max_range_m) && s.sensing.max_range_m < span) return;
  const double links = n * (n - 1.0) / 2.0;
  const double bytes = links * static_cast<double>(sizeof(Link) + sizeof(std::pair<int, int>));
  if (bytes <= kMaxLinkListBytes) return;
  const std::string range = std::isfinite(s.sensing.max_range_m)
                                ? fmt::format("a sensing range of {:g} m, which spans the whole start,",
                                              s.sensing.max_range_m)
                                : std::string("an unlimited sensing range");
  fail(sensing ? sensing["max_range_m"] : YAML::Node(), "sensing.max_range_m",
       fmt::format("{} UAVs with {} measure all {:.4g} pairs of UAVs and user: {:.3g} GB for the list of links, "
                   "above the limit of {:.3g} GB; expected a sensing.max_range_m that keeps the measurement graph "
                   "sparse",
                   start.cols(), range, links, bytes / 1e9, kMaxLinkListBytes / 1e9));
}

void Reader::check_distinct(const Formation& f, const std::string& key, std::string_view what) const {
  // Report the first UAV (in file order) that coincides with an earlier one.
  const auto pair = io::first_close_pair(f.points, kCoincidenceTolerance, kCoincidenceTolerance);
  if (!pair) return;
  const auto [later, earlier] = *pair;
  const Points& p = f.points;
  fail(f.marks[static_cast<std::size_t>(later)], index_key(key, static_cast<std::size_t>(later)),
       fmt::format("UAV {}'s {} position {} coincides with UAV {}'s (distance < 1e-9 m); expected distinct positions",
                   later + 1, what, format_vec(p.col(later)), earlier + 1));
}

void Reader::check_clear_of_user(const Formation& f, const std::string& key, const Vec& user,
                                 std::string_view what) const {
  for (Eigen::Index i = 0; i < f.points.cols(); ++i) {
    if (distance(f.points.col(i), user) < kCoincidenceTolerance) {
      fail(f.marks[static_cast<std::size_t>(i)], index_key(key, static_cast<std::size_t>(i)),
           fmt::format("UAV {}'s {} position {} coincides with the user at {}; expected a position away from the user",
                       i + 1, what, format_vec(f.points.col(i)), format_vec(user)));
    }
  }
}

void Reader::check_outside(const Formation& f, const std::string& key, const std::vector<Box>& boxes,
                           std::string_view what) const {
  const auto hit = io::first_box_hit(f.points, boxes, 0.0, [](const Vec& p, const Box& b) { return inside(p, b); });
  if (!hit) return;
  const auto [i, k] = *hit;
  fail(f.marks[static_cast<std::size_t>(i)], index_key(key, static_cast<std::size_t>(i)),
       fmt::format("UAV {}'s {} position {}{} is inside obstacle {} (obstacles[{}], {}); expected a free position",
                   i + 1, what, format_vec(f.points.col(i)),
                   f.origin.empty() ? std::string() : fmt::format(" ({})", f.origin), k + 1, k, format_box(boxes[k])));
}

void Reader::number_first(Formation& start, Formation& target, int k, const YAML::Node& key) const {
  if (k == 0) return;
  swap_with_first(start, k);
  swap_with_first(target, k);
  if (!turn_into_frame(target.points))
    fail(key, "uavs.reference",
         fmt::format("UAV {}'s target and UAV {}'s lie on one line through the origin, which leaves the frame's "
                     "xy-plane undefined; expected another UAV as UAV 1",
                     k + 1, k == 1 ? 1 : 2));  // the UAV numbered 2, as listed
}

void Reader::header(const YAML::Node& root, Scenario& s) const {
  if (const YAML::Node v = root["version"]) {
    integer(v, "version", 1, 1, "1 (the only scenario format version)");
  }
  s.name = std::filesystem::path(source_).stem().string();
  if (const YAML::Node v = root["name"]) {
    s.name = text(v, "name", "a scenario name");
    if (s.name.empty()) fail(v, "name", "expected a non-empty scenario name");
  }
  if (const YAML::Node v = root["dimension"]) {
    s.dimension = static_cast<int>(integer(v, "dimension", 2, 3, "2 or 3"));
  }
}

void Reader::user(const YAML::Node& v, Scenario& s) const {
  const int dim = s.dimension;
  if (!v.IsMap()) {
    s.user = position(v, "user", dim, "the user's position");
    return;
  }
  check_map(v, "user", {"path", "speed"}, "a walking user");
  const YAML::Node path = v["path"];
  if (!path) fail(v, "user.path", "required key missing: the user's waypoints, a list of at least 2 positions");
  if (!path.IsSequence() || path.size() < 2)
    fail(path, "user.path", fmt::format("expected a list of at least 2 {}-vectors, got {}", dim, describe(path)));
  for (std::size_t k = 0; k < path.size(); ++k)
    s.user_path.waypoints.push_back(position(path[k], index_key("user.path", k), dim, "a waypoint of the user"));
  const YAML::Node speed = v["speed"];
  if (!speed) fail(v, "user.speed", "required key missing: the user's walking speed in m/s");
  s.user_path.speed_mps = positive(speed, "user.speed", "a walking speed in m/s");
  s.user = s.user_path.waypoints.front();
}

/// Replay's `uavs: {count: N}`: the swarm's size without a launch formation (start and targets
/// D × N zeros, UAV 1 as numbered in the log).
Reader::Lists Reader::counted(const YAML::Node& uavs, int dim) const {
  for (const char* key : {"start", "target", "reference"})
    if (uavs[key])
      fail(uavs[key], child_key("uavs", key),
           "uavs.count stands for a swarm without a launch formation; expected uavs.start instead of uavs.count");
  Lists l;
  const int n = static_cast<int>(integer(uavs["count"], "uavs.count", 2, kMaxUavs));
  l.start.points = Points::Zero(dim, n);
  l.target.points = Points::Zero(dim, n);
  l.start.marks.assign(static_cast<std::size_t>(n), uavs.Mark());
  l.target.marks = l.start.marks;
  l.launch = false;
  return l;
}

Reader::Lists Reader::lists(const YAML::Node& uavs, int dim, const Vec& user) const {
  const bool replay = use_ == ScenarioUse::replay;
  if (replay)
    check_map(uavs, "uavs", {"start", "count", "target", "reference"}, "the uavs section");
  else
    check_map(uavs, "uavs", {"start", "target", "reference"}, "the uavs section");
  const YAML::Node start_node = uavs["start"];
  if (replay && uavs["count"]) return counted(uavs, dim);
  if (!start_node)
    fail(uavs, "uavs.start",
         replay ? "required key missing: the UAVs' start positions, or their count (uavs.count) for a replay"
                : "required key missing: the UAVs' start positions");
  Lists l;
  l.start = formation(start_node, "uavs.start", dim, user, true, 0);
  const int n = static_cast<int>(l.start.points.cols());
  // Targets are a formation in the relative frame (user at the origin, UAV 1 on +x, in 3-D
  // UAV 2 in the xy-plane): a generator builds it around the origin and, in 3-D, turns it
  // about +x into that frame (a helix or a sphere puts UAV 2 off the xy-plane).
  const Vec origin = Vec::Zero(dim);
  if (const YAML::Node t = uavs["target"]) {
    l.target = formation(t, "uavs.target", dim, origin, false, n);
    if (t.IsMap() && dim == 3 && n >= 2) {
      Points with_origin(dim, n + 1);
      with_origin << origin, l.target.points;
      if (const auto frame = relative_frame(with_origin))
        l.target.points = frame->to_relative(with_origin).rightCols(n);
    }
  } else {
    l.target.points = circle_formation(origin, kDefaultTargetRadius, n);
    l.target.marks.assign(static_cast<std::size_t>(n), uavs.Mark());
    l.target.origin = fmt::format("from the default target {{shape: circle, radius: {}}}", kDefaultTargetRadius);
  }
  check_coordinates(l.target, "uavs.target", "target");
  if (const YAML::Node r = uavs["reference"]) {
    if (r.IsScalar() && r.Scalar() == "auto")
      l.automatic = true;
    else
      l.reference = static_cast<int>(integer(r, "uavs.reference", 1, n,
                                             fmt::format("a UAV of the lists, an integer 1…{}, or auto (the one "
                                                         "numbered 1)", n))) - 1;
  }
  return l;
}

void Reader::check_user(const YAML::Node& root, const Scenario& s) const {
  if (s.user_path.moving()) {
    const YAML::Node u = root["user"];
    if (!(s.user_path.speed_mps < s.control.speed))
      fail(u["speed"], "user.speed",
           fmt::format("expected a walking speed below control.speed = {} m/s (the formation has to keep up), got {}",
                       s.control.speed, s.user_path.speed_mps));
    for (std::size_t k = 0; k + 1 < s.user_path.waypoints.size(); ++k)
      for (std::size_t o = 0; o < s.obstacles.size(); ++o)
        if (segment_intersects_box(s.user_path.waypoints[k], s.user_path.waypoints[k + 1], s.obstacles[o]))
          fail(u["path"][k + 1], index_key("user.path", k + 1),
               fmt::format("the user's walk from waypoint {} to {} crosses obstacles[{}]", k, k + 1, o));
  }
  for (std::size_t k = 0; k < s.obstacles.size(); ++k) {
    if (inside(s.user, s.obstacles[k])) {
      fail(root["user"], "user",
           fmt::format("the user at {} is inside obstacle {} (obstacles[{}], {}); expected a free position",
                       format_vec(s.user), k + 1, k, format_box(s.obstacles[k])));
    }
  }
}

void Reader::check_lists(Lists& l, const Scenario& s, const YAML::Node& uavs) const {
  check_distinct(l.start, "uavs.start", "start");
  check_clear_of_user(l.start, "uavs.start", s.user, "start");
  check_outside(l.start, "uavs.start", s.obstacles, "start");
  check_distinct(l.target, "uavs.target", "target");
  check_clear_of_user(l.target, "uavs.target", Vec::Zero(s.dimension), "target");
  number_first(l.start, l.target, l.reference, uavs["reference"]);
  // Obstacles are in the world: the targets go there through the start's relative frame (when
  // the start defines none, the simulator reports it). The message numbers the UAVs as listed.
  if (const auto frame = relative_frame(s.with_user(l.start.points))) {
    Formation world_target = l.target;
    world_target.points = frame->to_world(l.target.points);
    swap_with_first(world_target, l.reference);
    check_outside(world_target, "uavs.target", s.obstacles, "target");
  }
}

Scenario Reader::read(const YAML::Node& root) const {
  if (root.IsNull()) fail(YAML::Mark::null_mark(), "", "empty file: expected a scenario map with at least uavs.start");
  check_map(root, "", {"version", "name", "dimension", "user", "uavs", "obstacles", "sensing", "control", "simulation"},
            "the top level of the scenario");
  Scenario s;
  header(root, s);
  s.user = Vec::Zero(s.dimension);
  if (const YAML::Node v = root["user"]) user(v, s);
  if (const YAML::Node v = root["obstacles"]) s.obstacles = obstacles(v, s.dimension);
  const YAML::Node uavs = root["uavs"];
  if (!uavs) fail(root, "uavs.start", "required key missing: the UAVs' start positions");
  Lists l = lists(uavs, s.dimension, s.user);
  if (const YAML::Node v = root["sensing"]) sensing(v, s.sensing, static_cast<int>(l.start.points.cols()));
  if (const YAML::Node v = root["control"]) control(v, s.control);
  if (const YAML::Node v = root["simulation"]) simulation(v, s.simulation);

  // Cross-field rules.
  check_link_memory(s, l.start.points, root["sensing"]);
  check_user(root, s);
  const bool flight = use_ == ScenarioUse::flight;
  if (flight) check_lists(l, s, uavs);
  else number_first(l.start, l.target, l.reference, uavs["reference"]);  // the log's numbering
  s.launch_known = l.launch;
  s.start = l.start.points;
  s.target = l.target.points;
  s.reference = l.reference + 1;
  std::vector<double>& offsets = s.sensing.ranging.offsets_m;  // per node id as flown
  if (!offsets.empty()) std::swap(offsets[1], offsets[static_cast<std::size_t>(s.reference)]);
  if (flight) validate_navigation(s, source_);
  if (l.automatic) s.reference_rule = ReferenceRule::unresolved;
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Entry points.

Scenario parse_scenario(const std::string& yaml_text, const std::string& source, ScenarioUse use) {
  const YAML::Node root = load_yaml_document(yaml_text, source);
  try {
    return Reader(source, use).read(root);
  } catch (const YAML::Exception& e) {
    // Never reached by a well-formed reader; kept so that no yaml-cpp exception escapes.
    throw InputError(source, "", fmt::format("unexpected YAML error: {}", e.what()));
  }
}

std::optional<std::string> renumbering_caveat(const Scenario& s) {
  if (s.reference == 1) return std::nullopt;
  return fmt::format("uavs.reference: {1} numbers the UAV at position {0} of the lists 1 and the first listed {0}; "
                     "the ids 1 and {0} read here follow this numbering, not the lists' order",
                     s.reference, s.reference_rule == ReferenceRule::automatic ? "auto" : std::to_string(s.reference));
}

void renumber_reference(Scenario& s, int uav, const std::string& file) {
  const int n = s.uav_count();
  if (uav < 1 || uav > n) throw std::logic_error("renumber_reference: no such UAV");
  Scenario r = s;
  auto number = [&](int k) {  // list position k (0-based) to position 0, the targets turned
    if (k == 0) return;
    r.start.col(0).swap(r.start.col(k));
    r.target.col(0).swap(r.target.col(k));
    std::vector<double>& offsets = r.sensing.ranging.offsets_m;
    if (!offsets.empty()) std::swap(offsets[1], offsets[static_cast<std::size_t>(k) + 1]);
    if (!turn_into_frame(r.target))
      throw InputError(file, "uavs.reference",
                       fmt::format("UAV {}'s target and UAV {}'s lie on one line through the origin, which leaves "
                                   "the frame's xy-plane undefined; expected another UAV as UAV 1",
                                   uav, uav == 2 ? 1 : 2));
  };
  number(r.reference - 1);  // back to the lists' order
  r.reference = 1;
  number(uav - 1);
  r.reference = uav;
  validate_navigation(r, file);
  s = std::move(r);
}

Scenario load_scenario(const std::filesystem::path& file, ScenarioUse use) {
  return parse_scenario(read_input_file(file, "a scenario file"), file.string(), use);
}

}  // namespace skein
