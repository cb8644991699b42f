#include "skein/io/readings.h"

#include <Eigen/Geometry>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <unordered_map>

#include "skein/core/error.h"
#include "skein/sensing/observation.h"

namespace skein {
namespace {

constexpr std::array<const char*, 19> kKindNames = {
    "range_m",        "rss_dbm",        "azimuth_deg",    "azimuth_rad", "elevation_deg", "elevation_rad", "baseline_m",
    "velocity_x_mps", "velocity_y_mps", "velocity_z_mps", "origin_x_m",  "origin_y_m",    "origin_z_m",    "axis_x_x",
    "axis_x_y",       "axis_x_z",       "axis_y_x",       "axis_y_y",    "axis_y_z"};

constexpr double kDegree = std::numbers::pi / 180.0;
/// How far a pose axis may be from unit length (and, 3-D, the two axes from orthogonal).
constexpr double kAxisTolerance = 1e-6;
/// Node counts up to this use a dense (N+1)² table of pairs; larger ones a hash map.
constexpr long long kDensePairs = 1 << 20;

/// The pose kinds in the order of State::pose (origin x, y, z; axis x x, y, z; axis y x, y, z).
int pose_slot(ReadingKind k) { return static_cast<int>(k) - static_cast<int>(ReadingKind::origin_x_m); }
bool is_range(ReadingKind k) { return k == ReadingKind::range_m || k == ReadingKind::rss_dbm; }
bool is_azimuth(ReadingKind k) { return k == ReadingKind::azimuth_deg || k == ReadingKind::azimuth_rad; }
bool is_elevation(ReadingKind k) { return k == ReadingKind::elevation_deg || k == ReadingKind::elevation_rad; }
/// Kinds that exist only in 3-D.
bool is_3d_only(ReadingKind k) {
  return is_elevation(k) || k == ReadingKind::velocity_z_mps || k == ReadingKind::origin_z_m ||
         k == ReadingKind::axis_x_z || k >= ReadingKind::axis_y_x;
}
/// The axis of a velocity kind (x 0, y 1, z 2).
int velocity_axis(ReadingKind k) { return static_cast<int>(k) - static_cast<int>(ReadingKind::velocity_x_mps); }
/// The pose bits an epoch of dimension D must give (all of them, or none).
unsigned pose_mask(int dimension) {
  return dimension == 2 ? 0b000'011'011u : 0b111'111'111u;
}

ReadingProblem problem(std::size_t index, std::string key, std::string message) {
  return ReadingProblem{index, std::move(key), std::move(message)};
}

}  // namespace

const char* to_string(ReadingKind kind) { return kKindNames[static_cast<std::size_t>(kind)]; }

bool is_pose_kind(ReadingKind kind) { return kind >= ReadingKind::origin_x_m; }

bool is_velocity_kind(ReadingKind kind) {
  return kind >= ReadingKind::velocity_x_mps && kind <= ReadingKind::velocity_z_mps;
}

std::optional<ReadingKind> parse_reading_kind(std::string_view name) {
  for (std::size_t n = 0; n < kKindNames.size(); ++n)
    if (name == kKindNames[n]) return static_cast<ReadingKind>(n);
  return std::nullopt;
}

const std::string& reading_kind_names() {
  static const std::string names = [] {
    std::string s;
    for (const char* n : kKindNames) s += (s.empty() ? "" : ", ") + std::string(n);
    return s;
  }();
  return names;
}

Points known_nodes(int dimension, double baseline_m) {
  Points known = Points::Zero(dimension, 2);
  known(0, 1) = baseline_m;
  return known;
}

ReadingsModel ReadingsModel::from(const Scenario& s) {
  ReadingsModel m;
  m.dimension = s.dimension;
  m.uav_count = s.uav_count();
  m.model = s.sensing.model;
  m.reference_power_dbm = s.sensing.ranging.reference_power_dbm;
  m.path_loss_exponent = s.sensing.ranging.path_loss_exponent;
  m.noise = s.sensing.ranging.noise;
  m.law = s.sensing.ranging.law;
  if (!s.launch_known) {  // a replay without a launch: the map is the frame, the log gives d₁
    m.launch_frame.origin = Vec::Zero(s.dimension);
    m.launch_frame.rotation = Eigen::MatrixXd::Identity(s.dimension, s.dimension);
    m.launch_baseline_m = std::numeric_limits<double>::quiet_NaN();
    return m;
  }
  const Points world = s.with_user(s.start);
  const std::optional<RelativeFrame> frame = relative_frame(world);
  if (!frame) throw InputError(s.name, "uavs.start", "the launch formation defines no relative frame");
  m.launch_frame = *frame;
  // As the closed loop computes it: UAV 1's x in the launch frame.
  m.launch_baseline_m = frame->to_relative(world)(0, 1);
  return m;
}

// Named, not anonymous: EpochAssembler::State holds the type (GCC's -Wsubobject-linkage).
namespace assembler_internal {
/// One unordered pair of an epoch: its readings' values in the internal convention.
struct Pair {
  int a = 0, b = 0;  ///< a < b
  std::optional<double> range, azimuth, elevation;
  std::optional<bool> los;
  std::optional<double> sigma;        ///< its range reading's own σ [m]
  std::size_t first = 0;              ///< index of its first reading
  std::vector<std::size_t> readings;  ///< indices of its readings (for dropping)
};
/// The pair's member a range, azimuth or elevation reading fills.
inline std::optional<double> Pair::*pair_slot(ReadingKind kind) {
  return is_range(kind) ? &Pair::range : is_azimuth(kind) ? &Pair::azimuth : &Pair::elevation;
}
/// One node's velocity rows of an epoch.
struct Velocity {
  int node = 0;
  std::array<double, 3> value{};
  unsigned given = 0;                 ///< bit per axis
  double sigma = std::numeric_limits<double>::quiet_NaN();  ///< the largest σ its rows give
  std::size_t first = 0;              ///< index of its first row
  std::vector<std::size_t> readings;  ///< indices of its rows (for dropping)
};
}  // namespace assembler_internal
using assembler_internal::Pair;
using assembler_internal::Velocity;
using assembler_internal::pair_slot;

struct EpochAssembler::State {
  ReadingsModel model;
  bool open = false;
  bool any_epoch = false;
  int k = 0;
  double t_s = 0.0;
  std::size_t count = 0;                 ///< add() calls in this epoch
  std::vector<Pair> pairs;               ///< this epoch's pairs in order of first reading (storage reused)
  std::size_t used = 0;                  ///< pairs in use this epoch
  std::vector<int> dense;                ///< (N+1)² pair → index in pairs, −1 none
  std::unordered_map<long long, int> sparse;  ///< the same when (N+1)² is too large
  std::optional<double> baseline;        ///< this epoch's baseline_m
  std::size_t baseline_index = 0;
  std::vector<Velocity> velocities;      ///< this epoch's nodes with velocity rows, in order of their first
  std::unordered_map<int, std::size_t> velocity_index;  ///< node → its entry in velocities
  std::optional<double> range01;         ///< bearing model: this epoch's (0, 1) range, the baseline's fallback
  std::size_t range01_index = 0;
  std::array<double, 9> pose{};          ///< this epoch's pose rows, by pose_slot
  std::array<std::size_t, 9> pose_index{};
  unsigned pose_given = 0;               ///< bit per pose slot
  double carried_baseline = 0.0;         ///< the baseline of the previous epoch (or the launch)
  RelativeFrame carried_frame;           ///< the pose of the previous epoch (or the launch)

  /// Opens epoch k at t_s with no reading yet.
  void start(int epoch, double t) {
    open = true;
    any_epoch = true;
    k = epoch;
    t_s = t;
    count = 0;
    clear_pairs();
    velocities.clear();
    velocity_index.clear();
    baseline.reset();
    range01.reset();
    pose_given = 0;
  }

  long long key(int a, int b) const { return static_cast<long long>(a) * (model.uav_count + 1) + b; }
  int find(int a, int b) const {
    if (!dense.empty()) return dense[static_cast<std::size_t>(key(a, b))];
    const auto it = sparse.find(key(a, b));
    return it == sparse.end() ? -1 : it->second;
  }
  void insert(int a, int b, int index) {
    if (!dense.empty()) dense[static_cast<std::size_t>(key(a, b))] = index;
    else sparse[key(a, b)] = index;
  }
  void clear_pairs() {
    if (!dense.empty())
      for (std::size_t p = 0; p < used; ++p) dense[static_cast<std::size_t>(key(pairs[p].a, pairs[p].b))] = -1;
    sparse.clear();
    used = 0;
  }
  Pair& new_pair(int a, int b, std::size_t index) {
    if (used == pairs.size()) pairs.emplace_back();
    Pair& p = pairs[used];
    p.a = a;
    p.b = b;
    p.range.reset();
    p.azimuth.reset();
    p.elevation.reset();
    p.los.reset();
    p.sigma.reset();
    p.first = index;
    p.readings.clear();
    insert(a, b, static_cast<int>(used));
    ++used;
    return p;
  }

  // The steps of finish().
  /// The refusal of `r` as a duplicate of what the epoch holds; empty when its slot is free.
  std::optional<std::string> duplicate(const Reading& r) const;
  using Report = std::function<void(std::size_t first, std::string message, const std::vector<std::size_t>& indices)>;
  static constexpr std::size_t kLeftOut = static_cast<std::size_t>(-1);  ///< Pair::first of a pair left out
  /// Reports each pair that lacks a kind the model measures and marks it left out; the count of the others.
  std::size_t leave_out_incomplete_pairs(const Report& report);
  /// The epoch's complete velocities into `out` (a node giving only some axes reported).
  void write_velocities(const Report& report, Epoch& out) const;
  /// The complete pairs into `z`, in order; the (0, 1) range that may stand in for the baseline.
  std::optional<double> write_links(std::size_t links, Received& z) const;
  void carry_baseline(std::optional<double> pair01_range);
  /// What is wrong with a complete pose's axes ("" when they are orthonormal).
  std::string pose_defect() const;
  /// A complete, orthonormal pose becomes the carried frame; otherwise it is reported.
  void carry_pose(const Report& report);
};

void EpochAssembler::State::write_velocities(const Report& report, Epoch& out) const {
  out.velocities.reset();
  if (velocities.empty()) return;
  const int d = model.dimension;
  const unsigned all = (1u << d) - 1u;
  out.velocities = Points::Constant(d, model.uav_count + 1, std::numeric_limits<double>::quiet_NaN());
  out.velocity_sigma = Eigen::VectorXd::Constant(model.uav_count + 1, std::numeric_limits<double>::quiet_NaN());
  for (const Velocity& v : velocities) {
    if (v.given != all) {
      report(v.first, fmt::format("node {}'s velocity gives only some axes; expected velocity_x_mps{} (left out)",
                                  v.node, d == 3 ? ", velocity_y_mps and velocity_z_mps" : " and velocity_y_mps"),
             v.readings);
      continue;
    }
    for (int c = 0; c < d; ++c) (*out.velocities)(c, v.node) = v.value[static_cast<std::size_t>(c)];
    out.velocity_sigma[v.node] = v.sigma;
  }
}

std::size_t EpochAssembler::State::leave_out_incomplete_pairs(const Report& report) {
  const int angles = model.dimension - 1;
  const bool ranging = model.model != SensingModel::bearing;
  const bool bearing = model.model != SensingModel::ranging;
  std::size_t links = 0;
  for (std::size_t p = 0; p < used; ++p) {
    Pair& pair = pairs[p];
    const bool has_range = pair.range.has_value();
    const bool has_bearing = pair.azimuth && (angles == 1 || pair.elevation);
    if ((ranging && !has_range) || (bearing && !has_bearing)) {
      std::string lack = ranging && !has_range ? "a range (range_m or rss_dbm)"
                         : !pair.azimuth       ? "an azimuth"
                                               : "an elevation";
      report(pair.first,
             fmt::format("incomplete pair: ({}, {}) in epoch k = {} lacks {}; under sensing.model: {} every measured "
                         "pair carries {}",
                         pair.a, pair.b, k, lack, to_string(model.model),
                         model.model == SensingModel::ranging ? "a range"
                         : model.model == SensingModel::bearing
                             ? (angles == 1 ? "an azimuth" : "an azimuth and an elevation")
                             : (angles == 1 ? "a range and an azimuth" : "a range, an azimuth and an elevation")),
             pair.readings);
      pair.first = kLeftOut;
      continue;
    }
    ++links;
  }
  return links;
}

std::optional<double> EpochAssembler::State::write_links(std::size_t links, Received& z) const {
  const int angles = model.dimension - 1;
  const bool ranging = model.model != SensingModel::bearing;
  const bool bearing = model.model != SensingModel::ranging;
  z.links.resize(links);
  z.range.resize(ranging ? static_cast<Eigen::Index>(links) : 0);
  z.bearing.resize(bearing ? angles : 0, bearing ? static_cast<Eigen::Index>(links) : 0);
  std::optional<double> pair01_range;
  std::size_t l = 0;
  for (std::size_t p = 0; p < used; ++p) {
    const Pair& pair = pairs[p];
    if (pair.first == kLeftOut) continue;
    z.links[l] = ReceivedLink{pair.a, pair.b, pair.los, pair.sigma};
    if (ranging) z.range[static_cast<Eigen::Index>(l)] = *pair.range;
    if (bearing) {
      z.bearing(0, static_cast<Eigen::Index>(l)) = *pair.azimuth;
      if (angles == 2) z.bearing(1, static_cast<Eigen::Index>(l)) = *pair.elevation;
    }
    if (pair.a == 0 && pair.b == 1 && ranging) pair01_range = pair.range;
    ++l;
  }
  return ranging ? pair01_range : range01;
}

void EpochAssembler::State::carry_baseline(std::optional<double> pair01_range) {
  if (baseline) carried_baseline = *baseline;
  // The (0, 1) range stands in for the baseline only when positive: the gaussian law's
  // readings can be ≤ 0, and a frame needs d1 > 0 (else the previous baseline is kept).
  else if (pair01_range && *pair01_range > 0.0) carried_baseline = *pair01_range;
}

std::string EpochAssembler::State::pose_defect() const {
  const auto& q = pose;
  const Eigen::Vector3d ax(q[3], q[4], model.dimension == 3 ? q[5] : 0.0);
  const Eigen::Vector3d ay(q[6], q[7], q[8]);
  if (std::abs(ax.norm() - 1.0) > kAxisTolerance)
    return fmt::format("the frame's x-axis ({}, {}{}) is not a unit vector (length {})", ax[0], ax[1],
                       model.dimension == 3 ? fmt::format(", {}", ax[2]) : "", ax.norm());
  if (model.dimension == 3 && std::abs(ay.norm() - 1.0) > kAxisTolerance)
    return fmt::format("the frame's y-axis ({}, {}, {}) is not a unit vector (length {})", ay[0], ay[1], ay[2], ay.norm());
  if (model.dimension == 3 && std::abs(ax.dot(ay)) > kAxisTolerance)
    return fmt::format("the frame's axes are not orthogonal (x·y = {})", ax.dot(ay));
  return {};
}

void EpochAssembler::State::carry_pose(const Report& report) {
  const unsigned need = pose_mask(model.dimension);
  std::vector<std::size_t> indices;
  std::size_t first = static_cast<std::size_t>(-1);  // the first pose reading's index
  for (int slot = 0; slot < 9; ++slot)
    if (pose_given & (1u << slot)) {
      indices.push_back(pose_index[static_cast<std::size_t>(slot)]);
      first = std::min(first, pose_index[static_cast<std::size_t>(slot)]);
    }
  std::string missing;
  for (int slot = 0; slot < 9; ++slot)
    if ((need & (1u << slot)) && !(pose_given & (1u << slot)))
      missing += (missing.empty() ? "" : ", ") +
                 std::string(to_string(static_cast<ReadingKind>(slot + static_cast<int>(ReadingKind::origin_x_m))));
  const std::string bad = missing.empty() ? pose_defect() : std::string();
  if (!missing.empty()) {
    report(first, fmt::format("incomplete pose in epoch k = {}: missing {}; expected every pose row or none", k, missing),
           indices);
  } else if (!bad.empty()) {
    report(first, fmt::format("bad pose in epoch k = {}: {}", k, bad), indices);
  } else {
    RelativeFrame& f = carried_frame;
    const int d = model.dimension;
    f.origin.resize(d);
    f.rotation.setZero(d, d);
    for (int c = 0; c < d; ++c) {
      f.origin[c] = pose[static_cast<std::size_t>(c)];
      f.rotation(0, c) = pose[static_cast<std::size_t>(3 + c)];
    }
    if (d == 3)
      for (int c = 0; c < 3; ++c) f.rotation(1, c) = pose[static_cast<std::size_t>(6 + c)];
    complete_rotation(f.rotation);  // as relative_frame completes it (core/frame.h)
  }
}

EpochAssembler::EpochAssembler(ReadingsModel model) : state_(std::make_unique<State>()) {
  State& s = *state_;
  s.model = std::move(model);
  const long long nodes = s.model.uav_count + 1LL;
  if (nodes * nodes <= kDensePairs) s.dense.assign(static_cast<std::size_t>(nodes * nodes), -1);
  s.carried_baseline = s.model.launch_baseline_m;
  s.carried_frame = s.model.launch_frame;
}

EpochAssembler::~EpochAssembler() = default;
EpochAssembler::EpochAssembler(EpochAssembler&&) noexcept = default;
EpochAssembler& EpochAssembler::operator=(EpochAssembler&&) noexcept = default;

const ReadingsModel& EpochAssembler::model() const { return state_->model; }
bool EpochAssembler::open() const { return state_->open; }

std::optional<ReadingProblem> EpochAssembler::begin(int k, double t_s) {
  State& s = *state_;
  if (k < 0) return problem(0, "k", fmt::format("expected an epoch number k ≥ 0, got {}", k));
  if (!std::isfinite(t_s)) return problem(0, "t_s", fmt::format("expected a finite time in s, got {}", t_s));
  if (s.any_epoch && k <= s.k)
    return problem(0, "k",
                   fmt::format("epoch going backwards: k = {} after epoch k = {}; expected each epoch's lines "
                               "together and k increasing",
                               k, s.k));
  if (s.any_epoch && t_s < s.t_s)
    return problem(0, "t_s",
                   fmt::format("time going backwards: t_s = {} after {} of epoch k = {}; expected t_s "
                               "non-decreasing",
                               t_s, s.t_s, s.k));
  s.start(k, t_s);
  return std::nullopt;
}

std::optional<ReadingProblem> EpochAssembler::begin_part(double t_s) {
  State& s = *state_;
  if (!s.any_epoch) return problem(0, "t_s", "a part of an epoch before any epoch began");
  if (!(t_s >= s.t_s))
    return problem(0, "t_s",
                   fmt::format("time going backwards: t_s = {} after {} within epoch k = {}; expected t_s "
                               "non-decreasing",
                               t_s, s.t_s, s.k));
  s.start(s.k, t_s);
  return std::nullopt;
}

namespace {

/// The reading's value checked on its own and brought to the internal convention (radians,
/// metres, the direction of Δ = p_a − p_b); a problem when it is out of its domain.
std::optional<ReadingProblem> checked_value(const Reading& r, const ReadingsModel& m, std::size_t index,
                                            double& value) {
  const char* kind = to_string(r.kind);
  if (!std::isfinite(r.value))
    return problem(index, "value", fmt::format("expected a finite {} value, got {}", kind, r.value));
  value = r.value;
  switch (r.kind) {
    case ReadingKind::range_m:
      if (!is_range_reading(r.value, m.noise))
        return problem(index, "value",
                       fmt::format("expected a range_m greater than 0 (sensing.ranging.noise: lognormal), got {}",
                                   r.value));
      return std::nullopt;
    case ReadingKind::baseline_m:
      if (!(r.value > 0.0))
        return problem(index, "value", fmt::format("expected a {} greater than 0, got {}", kind, r.value));
      return std::nullopt;
    case ReadingKind::rss_dbm: {
      if (m.law == RangingLaw::additive)
        return problem(index, "kind",
                       "an rss_dbm reading, but sensing.ranging.law is additive (time of flight): expected range_m");
      if (!m.reference_power_dbm)
        return problem(index, "kind",
                       "an rss_dbm reading needs the scenario's calibration: expected "
                       "sensing.ranging.reference_power_dbm (the received power at 1 m)");
      value = std::pow(10.0, (*m.reference_power_dbm - r.value) / (10.0 * m.path_loss_exponent));
      if (!(value > 0.0 && std::isfinite(value)))
        return problem(index, "value",
                       fmt::format("rss_dbm {} maps to no finite positive range (d = 10^(({} − {}) / (10·{})) = {})",
                                   r.value, *m.reference_power_dbm, r.value, m.path_loss_exponent, value));
      return std::nullopt;
    }
    case ReadingKind::azimuth_deg:
    case ReadingKind::azimuth_rad:
      if (r.kind == ReadingKind::azimuth_deg) value = r.value * kDegree;
      if (r.i < r.j) value = wrap_angle(value + std::numbers::pi);
      return std::nullopt;
    case ReadingKind::elevation_deg:
    case ReadingKind::elevation_rad: {
      // A direction's elevation lies in [−π/2, π/2]; an NLOS outlier of the AOA model
      // (docs/model.md) is uniform on the whole circle, so a reading may lie anywhere in [−π, π].
      const bool deg = r.kind == ReadingKind::elevation_deg;
      const double limit = deg ? 180.0 : std::numbers::pi;
      if (!(std::abs(r.value) <= limit))
        return problem(index, "value", fmt::format("expected an elevation in [−{0}, {0}] {1}, got {2}", deg ? "180" : "π",
                                                   deg ? "deg" : "rad", r.value));
      if (deg) value = r.value * kDegree;
      if (r.i < r.j) value = -value;
      return std::nullopt;
    }
    case ReadingKind::axis_x_x:
    case ReadingKind::axis_x_y:
    case ReadingKind::axis_x_z:
    case ReadingKind::axis_y_x:
    case ReadingKind::axis_y_y:
    case ReadingKind::axis_y_z:
      if (!(std::abs(r.value) <= 1.0 + kAxisTolerance))
        return problem(index, "value",
                       fmt::format("expected a component of a unit vector, in [−1, 1], got {}", r.value));
      return std::nullopt;
    default:
      return std::nullopt;
  }
}

}  // namespace

namespace {

/// The reading's ids, kind and flag checked on their own against the model.
std::optional<ReadingProblem> check(const Reading& r, const ReadingsModel& m, std::size_t index) {
  const int n = m.uav_count;
  const char* kind = to_string(r.kind);
  for (const auto& [id, key] : {std::pair{r.i, "i"}, std::pair{r.j, "j"}})
    if (id < 0 || id > n)
      return problem(index, key,
                     fmt::format("unknown node id {}: expected 0 (the user) or a UAV 1..{}", id, n));
  if (m.dimension == 2 && is_3d_only(r.kind))
    return problem(index, "kind", fmt::format("{} is a 3-D reading; the scenario is 2-D", kind));
  if (is_pose_kind(r.kind)) {
    if (r.i != 0 || r.j != 0)
      return problem(index, "i", fmt::format("a pose row ({}) is on (i, j) = (0, 0), got ({}, {})", kind, r.i, r.j));
  } else if (is_velocity_kind(r.kind)) {
    if (r.i != r.j)
      return problem(index, "j",
                     fmt::format("a velocity row ({}) is a node's own, on (i, j) = (n, n), got ({}, {})", kind, r.i, r.j));
  } else if (r.i == r.j) {
    return problem(index, "j", fmt::format("expected two different nodes, got i = j = {}", r.i));
  }
  if (r.kind == ReadingKind::baseline_m && (std::min(r.i, r.j) != 0 || std::max(r.i, r.j) != 1))
    return problem(index, "i",
                   fmt::format("baseline_m is the user's distance to UAV 1, on (i, j) = (0, 1); got ({}, {})", r.i, r.j));
  const bool on_baseline = std::min(r.i, r.j) == 0 && std::max(r.i, r.j) == 1;
  if (is_range(r.kind) && m.model == SensingModel::bearing && !on_baseline)
    return problem(index, "kind",
                   fmt::format("a {} reading between UAVs, but the scenario measures bearings only "
                               "(sensing.model: bearing; a (0, 1) range serves as the baseline)",
                               kind));
  if ((is_azimuth(r.kind) || is_elevation(r.kind)) && m.model == SensingModel::ranging)
    return problem(index, "kind",
                   fmt::format("a {} reading, but the scenario measures ranges only (sensing.model: ranging)", kind));
  if (r.los && (is_pose_kind(r.kind) || is_velocity_kind(r.kind) || r.kind == ReadingKind::baseline_m))
    return problem(index, "los", fmt::format("a {} row carries no LOS flag; expected an empty los", kind));
  if (r.sigma) {
    const bool velocity = is_velocity_kind(r.kind);
    if (r.kind != ReadingKind::range_m && !velocity)
      return problem(index, "sigma",
                     fmt::format("only a range_m reading (m) or a velocity row (m/s) carries a sigma, got one on a row "
                                 "of kind {}",
                                 kind));
    if (!(std::isfinite(*r.sigma) && *r.sigma > 0.0))
      return problem(index, "sigma", fmt::format("expected a standard deviation in {} greater than 0, got {}",
                                                 velocity ? "m/s" : "m", *r.sigma));
    if (!velocity && m.noise == RangingNoise::lognormal)
      return problem(index, "sigma",
                     "a per-reading sigma is the gaussian law's (z ~ N(d, σ²)); sensing.ranging.noise is lognormal");
  }
  return std::nullopt;
}

}  // namespace

/// What the open epoch already holds of `r`'s slot — its pose row, the baseline, its pair's
/// range, azimuth or elevation — as the refusal of a duplicate; empty when the slot is free.
/// `r`'s ids must be valid (check()).
std::optional<std::string> EpochAssembler::State::duplicate(const Reading& r) const {
  if (is_pose_kind(r.kind)) {
    if (!(pose_given & (1u << pose_slot(r.kind)))) return std::nullopt;
    return fmt::format("duplicate pose row: {} already given in epoch k = {}", to_string(r.kind), k);
  }
  if (r.kind == ReadingKind::baseline_m) {
    if (!baseline) return std::nullopt;
    return fmt::format("duplicate baseline_m in epoch k = {}", k);
  }
  if (is_velocity_kind(r.kind)) {
    const auto it = velocity_index.find(r.i);
    if (it == velocity_index.end() || !(velocities[it->second].given & (1u << velocity_axis(r.kind)))) return std::nullopt;
    return fmt::format("duplicate velocity: node {} already gives {} in epoch k = {}", r.i, to_string(r.kind), k);
  }
  if (is_range(r.kind) && model.model == SensingModel::bearing) {  // the (0, 1) range: the baseline's fallback
    if (!range01) return std::nullopt;
    return fmt::format("duplicate pair: (0, 1) already carries a range in epoch k = {}", k);
  }
  const int a = std::min(r.i, r.j), b = std::max(r.i, r.j);
  const int found = find(a, b);
  if (found < 0 || !(pairs[static_cast<std::size_t>(found)].*pair_slot(r.kind))) return std::nullopt;
  const char* what = is_range(r.kind) ? "a range" : is_azimuth(r.kind) ? "an azimuth" : "an elevation";
  return fmt::format("duplicate pair: ({}, {}) already carries {} in epoch k = {}", a, b, what, k);
}

bool EpochAssembler::holds(const Reading& r) const {
  const State& s = *state_;
  const int n = s.model.uav_count;
  if (r.i < 0 || r.i > n || r.j < 0 || r.j > n) return false;  // add() refuses it
  return s.duplicate(r).has_value();
}

std::optional<ReadingProblem> EpochAssembler::add(const Reading& r) {
  State& s = *state_;
  const std::size_t index = s.count++;
  if (!s.open) return problem(index, "", "a reading outside an epoch (begin() first)");
  if (auto p = check(r, s.model, index)) return p;
  double value = 0.0;
  if (auto p = checked_value(r, s.model, index, value)) return p;
  if (auto d = s.duplicate(r)) return problem(index, "kind", std::move(*d));
  if (is_pose_kind(r.kind)) {
    const int slot = pose_slot(r.kind);
    s.pose_given |= 1u << slot;
    s.pose[static_cast<std::size_t>(slot)] = r.value;
    s.pose_index[static_cast<std::size_t>(slot)] = index;
    return std::nullopt;
  }
  if (r.kind == ReadingKind::baseline_m) {
    s.baseline = value;
    s.baseline_index = index;
    return std::nullopt;
  }
  if (is_velocity_kind(r.kind)) {
    const auto [it, fresh] = s.velocity_index.try_emplace(r.i, s.velocities.size());
    if (fresh) s.velocities.push_back(Velocity{r.i, {}, 0, std::numeric_limits<double>::quiet_NaN(), index, {}});
    Velocity& v = s.velocities[it->second];
    v.value[static_cast<std::size_t>(velocity_axis(r.kind))] = value;
    v.given |= 1u << velocity_axis(r.kind);
    if (r.sigma && !(v.sigma >= *r.sigma)) v.sigma = *r.sigma;
    v.readings.push_back(index);
    return std::nullopt;
  }
  if (is_range(r.kind) && s.model.model == SensingModel::bearing) {  // the (0, 1) range: the baseline's fallback
    s.range01 = value;
    s.range01_index = index;
    return std::nullopt;
  }
  const int a = std::min(r.i, r.j), b = std::max(r.i, r.j);
  const int found = s.find(a, b);
  Pair* pair = found >= 0 ? &s.pairs[static_cast<std::size_t>(found)] : nullptr;
  if (pair && r.los && pair->los && *pair->los != *r.los)
    return problem(index, "los",
                   fmt::format("conflicting LOS flags: the pair ({}, {}) is reported {} by another reading of "
                               "epoch k = {}",
                               a, b, *pair->los ? "LOS" : "NLOS", s.k));
  if (!pair) pair = &s.new_pair(a, b, index);
  pair->*pair_slot(r.kind) = value;
  if (r.los) pair->los = r.los;
  if (r.sigma) pair->sigma = r.sigma;
  pair->readings.push_back(index);
  return std::nullopt;
}

void EpochAssembler::finish(Epoch& out, std::vector<ReadingProblem>* incomplete, std::vector<std::size_t>* dropped) {
  State& s = *state_;
  if (incomplete) incomplete->clear();
  if (dropped) dropped->clear();
  const State::Report report = [&](std::size_t first, std::string message, const std::vector<std::size_t>& indices) {
    if (incomplete) incomplete->push_back(problem(first, "", std::move(message)));
    if (dropped) dropped->insert(dropped->end(), indices.begin(), indices.end());
  };
  const std::size_t links = s.leave_out_incomplete_pairs(report);
  out.k = s.k;
  out.t_s = s.t_s;
  s.carry_baseline(s.write_links(links, out.z));
  if (s.pose_given != 0) s.carry_pose(report);
  s.write_velocities(report, out);
  out.baseline_m = s.carried_baseline;
  out.known = known_nodes(s.model.dimension, out.baseline_m);
  out.frame = s.carried_frame;
  out.commands.reset();
  out.user_motion.reset();
  s.open = false;
}

void convert_epoch(EpochAssembler& assembler, int k, double t_s, const std::vector<Reading>& readings,
                   const ReadingLocator& where, Epoch& out) {
  auto raise = [&](const ReadingProblem& p) {
    auto [source, key] = where(p.index, p.key);
    throw InputError(std::move(source), std::move(key), p.message);
  };
  if (auto p = assembler.begin(k, t_s)) raise(*p);
  for (const Reading& r : readings)
    if (auto p = assembler.add(r)) raise(*p);
  std::vector<ReadingProblem> incomplete;
  assembler.finish(out, &incomplete);
  if (!incomplete.empty()) raise(incomplete.front());
}

void epoch_readings(const Received& z, double baseline_m, const RelativeFrame& frame, std::vector<Reading>& out) {
  out.clear();
  const Eigen::Index dim = frame.rotation.rows();
  for (std::size_t l = 0; l < z.links.size(); ++l) {
    const ReceivedLink& link = z.links[l];
    const auto c = static_cast<Eigen::Index>(l);
    // Row (b, a): the direction from b toward a, the internal convention as it stands.
    if (z.range.size() > 0) out.push_back({link.j, link.i, ReadingKind::range_m, z.range[c], link.reported_los, link.sigma_m});
    if (z.bearing.size() > 0) {
      out.push_back({link.j, link.i, ReadingKind::azimuth_rad, z.bearing(0, c), link.reported_los, std::nullopt});
      if (z.bearing.rows() > 1)
        out.push_back({link.j, link.i, ReadingKind::elevation_rad, z.bearing(1, c), link.reported_los, std::nullopt});
    }
  }
  out.push_back({0, 1, ReadingKind::baseline_m, baseline_m, std::nullopt, std::nullopt});
  const auto origin = static_cast<int>(ReadingKind::origin_x_m);
  const auto axis_x = static_cast<int>(ReadingKind::axis_x_x);
  const auto axis_y = static_cast<int>(ReadingKind::axis_y_x);
  for (Eigen::Index c = 0; c < dim; ++c)
    out.push_back({0, 0, static_cast<ReadingKind>(origin + c), frame.origin[c], std::nullopt, std::nullopt});
  for (Eigen::Index c = 0; c < dim; ++c)
    out.push_back({0, 0, static_cast<ReadingKind>(axis_x + c), frame.rotation(0, c), std::nullopt, std::nullopt});
  if (dim == 3)
    for (Eigen::Index c = 0; c < dim; ++c)
      out.push_back({0, 0, static_cast<ReadingKind>(axis_y + c), frame.rotation(1, c), std::nullopt, std::nullopt});
}

}  // namespace skein
