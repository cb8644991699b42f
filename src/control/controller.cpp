#include "skein/control/controller.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace skein {

// Named, not anonymous: Controller::Workspace holds these types (GCC's -Wsubobject-linkage).
namespace controller_internal {

/// A step or a constraint normal: D ≤ 3 entries, stored inline.
using Step = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 3, 1>;

/// One activated constraint in the form nᵀu ≥ b (guarded) with its raw g (paper).
struct Constraint {
  Step n;
  double g = 0.0;
  double b = 0.0;
  bool escape = true;  ///< may start or keep the guarded deadlock escape (wall following)
};
using Constraints = std::vector<Constraint>;

}  // namespace controller_internal

namespace {

using controller_internal::Constraint;
using controller_internal::Constraints;
using controller_internal::Step;

/// The small dense algebra of the projections over m constraints: stored inline up to
/// `Max` constraints (no heap), on the heap beyond (Max = Eigen::Dynamic). The sizes stay
/// dynamic at compile time, so Eigen runs the same kernels on both and the steps agree to the bit.
constexpr int kInlineConstraints = 16;
template <int Max>
using SmallMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, Max, Max>;
template <int Max>
using SmallVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, Max, 1>;

/// Moore–Penrose pseudo-inverse of a small symmetric positive semi-definite matrix.
template <int Max>
SmallMatrix<Max> pinv_sym(const SmallMatrix<Max>& g) {
  Eigen::SelfAdjointEigenSolver<SmallMatrix<Max>> eig(g);
  const SmallVector<Max>& l = eig.eigenvalues();
  const double cut = 1e-10 * std::max(1.0, l.cwiseAbs().maxCoeff());
  SmallVector<Max> inv = SmallVector<Max>::Zero(l.size());
  for (Eigen::Index k = 0; k < l.size(); ++k)
    if (l[k] > cut) inv[k] = 1.0 / l[k];
  return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
}

template <int Max>
SmallMatrix<Max> normals(const Constraints& cs, const std::vector<int>& idx, Eigen::Index dim) {
  SmallMatrix<Max> n(dim, static_cast<Eigen::Index>(idx.size()));
  for (std::size_t k = 0; k < idx.size(); ++k) n.col(static_cast<Eigen::Index>(k)) = cs[idx[k]].n;
  return n;
}

/// argmin ‖u − s‖ subject to nᵀu = b on the set `idx` (min-norm correction).
template <int Max>
Step project_equal(const Step& s, const Constraints& cs, const std::vector<int>& idx,
                   SmallVector<Max>* multipliers = nullptr) {
  if (idx.empty()) return s;
  const SmallMatrix<Max> n = normals<Max>(cs, idx, s.size());
  SmallVector<Max> rhs(static_cast<Eigen::Index>(idx.size()));
  for (std::size_t k = 0; k < idx.size(); ++k) rhs[static_cast<Eigen::Index>(k)] = cs[idx[k]].b - cs[idx[k]].n.dot(s);
  const SmallVector<Max> lambda = pinv_sym<Max>(n.transpose() * n) * rhs;
  if (multipliers) *multipliers = lambda;
  return s + n * lambda;
}

bool feasible(const Step& u, const Constraints& cs, double tol) {
  return std::all_of(cs.begin(), cs.end(), [&](const Constraint& c) { return c.n.dot(u) >= c.b - tol; });
}

/// Greedy active-set projection of s onto {u : nᵀu ≥ b for all constraints}; the result is
/// feasible whenever u = 0 is (all b ≤ 0): it is scaled back into the polytope if needed.
/// `active` is workspace.
template <int Max>
Step project_feasible(const Step& s, const Constraints& cs, double tol, std::vector<int>& active, int* projected) {
  active.clear();
  Step u = s;
  const int max_iter = static_cast<int>(cs.size()) + 2 * static_cast<int>(s.size()) + 2;
  for (int iter = 0; iter < max_iter; ++iter) {
    int worst = -1;
    double worst_gap = tol;
    for (int c = 0; c < static_cast<int>(cs.size()); ++c) {
      if (std::find(active.begin(), active.end(), c) != active.end()) continue;
      const double gap = cs[c].b - cs[c].n.dot(u);
      if (gap > worst_gap) { worst_gap = gap; worst = c; }
    }
    if (worst < 0) break;
    active.push_back(worst);
    SmallVector<Max> lambda;
    u = project_equal<Max>(s, cs, active, &lambda);
    // KKT: a constraint with a negative multiplier is not binding; drop it.
    for (Eigen::Index k = lambda.size() - 1; k >= 0; --k)
      if (lambda[k] < -1e-12 && active.size() > 1) active.erase(active.begin() + k);
    if (static_cast<Eigen::Index>(active.size()) != lambda.size()) u = project_equal<Max>(s, cs, active);
  }
  if (projected) *projected += static_cast<int>(active.size());
  if (feasible(u, cs, tol)) return u;
  // Scale back: t u with the largest t ∈ [0, 1] inside every half-space containing 0.
  double t = 1.0;
  for (const Constraint& c : cs) {
    const double nu = c.n.dot(u);
    if (nu < c.b - tol && nu < 0.0) t = std::min(t, std::max(0.0, c.b / nu));
  }
  return t * u;
}

/// Unit normal from j to i into `n`; a fixed direction for coincident nodes (never NaN).
void pair_normal(const VecRef& pi, const VecRef& pj, double d, int i, int j, Step& n) {
  if (d > 1e-12) {
    n = (pi - pj) / d;
    return;
  }
  n.setZero(pi.size());
  n[0] = i > j ? 1.0 : -1.0;
}

/// Whether ‖a − b‖ certainly exceeds `reach`: the squared distance beyond reach² by a relative
/// 1e-9, far above its rounding. A cheap pre-test; the constraint itself is decided on ‖a − b‖.
bool clearly_beyond(const double* a, const double* b, Eigen::Index dim, double reach) {
  double d2 = 0.0;
  for (Eigen::Index r = 0; r < dim; ++r) {
    const double t = a[r] - b[r];
    d2 += t * t;
  }
  return reach >= 0.0 && d2 > reach * reach * (1.0 + 1e-9);
}

template <int Max>
Step paper_step(const Step& s, const Constraints& cs, std::vector<int>& all) {
  if (cs.empty()) return s;
  all.resize(cs.size());
  for (std::size_t k = 0; k < cs.size(); ++k) all[k] = static_cast<int>(k);
  const SmallMatrix<Max> n = normals<Max>(cs, all, s.size());
  SmallVector<Max> g(static_cast<Eigen::Index>(cs.size()));
  for (std::size_t k = 0; k < cs.size(); ++k) g[static_cast<Eigen::Index>(k)] = cs[k].g;
  const SmallMatrix<Max> gp = pinv_sym<Max>(n.transpose() * n);
  // u = P s − N (NᵀN)⁺ g,  P = I − N (NᵀN)⁺ Nᵀ
  const SmallVector<Max> ns = n.transpose() * s;
  return s - n * (gp * ns) - n * (gp * g);
}

/// "Keep right": s turned by −90° in the xy-plane.
Step right_of(const Step& s) {
  Step r = Step::Zero(s.size());
  r[0] = s[1];
  r[1] = -s[0];
  return r;
}

/// The side a slide along the blocking constraint `n` takes: +1 the tangent on the right of
/// s, −1 the one on its left — the right (the rule two UAVs head-on both keep) unless s
/// itself runs along the wall to the left by more than a quarter of its length, where the
/// right would turn the UAV away from its target.
int slide_side(const Step& s, const Step& n) {
  const Step r = right_of(s);
  const Step along = s - s.dot(n) * n;
  const double quarter = 0.25 * s.norm();
  return along.norm() > quarter && along.dot(r - r.dot(n) * n) < 0.0 ? -1 : +1;
}

/// The guarded law for one UAV. `side` is the UAV's deadlock memory (in/out: 0 not sliding,
/// ±1 sliding on the side slide_side() chose when the slide started); `active` and `bad` are
/// workspace.
template <int Max>
Step guarded_step(const Step& s, const Constraints& cs, double gamma, double tol, signed char& side,
                  std::vector<int>& active, std::vector<int>& bad, ControlStats& stats) {
  // A violated constraint (g < 0: actuation error pushed the UAV in) has b > 0: the
  // projection then moves out while keeping the nominal step's tangential part, so a UAV
  // jostled at a boundary still progresses along it. Only if that fails, restore alone: the
  // min-norm step onto every violated boundary.
  int projected = 0;  // of the step finally taken (a slide projects again)
  Step u = project_feasible<Max>(s, cs, tol, active, &projected);
  if (!feasible(u, cs, tol)) {
    bad.clear();
    for (int c = 0; c < static_cast<int>(cs.size()); ++c)
      if (cs[c].b > 0.0) bad.push_back(c);
    u = project_equal<Max>(Step::Zero(s.size()), cs, bad);
  }
  const double sn = s.norm();
  if (sn <= tol) {
    side = 0;
    stats.projected += projected;
    return u;
  }
  // Deadlock escape (wall following). The projected gradient has local minima: in front
  // of an obstacle face with the target behind it, or two UAVs head-on, the tangential part
  // of s points back to the axis from either side and the UAV chatters in place. A UAV
  // starts sliding when a constraint at its boundary meets s more than 60° head-on, and
  // keeps sliding — along a tangent on one side of s (slide_side), the same side while the
  // slide lasts — while an activated constraint still opposes s (sᵀn < 0); then it leaves the
  // wall, like the Bug algorithms.
  const Constraint* block = nullptr;
  double most = 0.0;
  for (const Constraint& c : cs) {
    const double opposed = -c.n.dot(s);
    if (opposed <= most || !c.escape) continue;
    const bool blocks = side != 0 || (c.b > -1e-6 && c.n.dot(u) <= c.b + 1e-9 && opposed > 0.5 * sn);
    if (blocks) {
      most = opposed;
      block = &c;
    }
  }
  if (!block) {
    side = 0;
  } else {
    if (side == 0) side = static_cast<signed char>(slide_side(s, block->n));
    const Step r = right_of(s) * static_cast<double>(side);
    Step t = r - r.dot(block->n) * block->n;
    if (t.norm() > 1e-12 * sn) {
      t *= sn / t.norm();
      projected = 0;
      u = project_feasible<Max>(t, cs, tol, active, &projected);
      ++stats.slides;
    }
  }
  stats.projected += projected;
  if (u.norm() < 1e-3 * sn) ++stats.stopped;
  // At most γ. Scaling toward 0 stays feasible: every half-space here contains u = 0.
  const double len = u.norm();
  if (len > gamma) u *= gamma / len;
  return u;
}

/// Each node's candidate partners: the nodes within `reach`, ascending as in the full scan.
void partners_within(const Points& positions, double reach, std::vector<std::vector<int>>& near) {
  near.resize(static_cast<std::size_t>(positions.cols()));
  for (const auto& [a, b] : pairs_within(positions, reach * (1.0 + 1e-12) + 1e-12)) {
    near[static_cast<std::size_t>(a)].push_back(b);
    near[static_cast<std::size_t>(b)].push_back(a);
  }
  for (auto& list : near) std::sort(list.begin(), list.end());
}

/// UAV i's active constraints toward the other nodes: those of `partners`, or every node.
void add_pair_constraints(const ControllerOptions& o, const Points& positions, int i, const std::vector<int>* partners,
                          Constraints& cs) {
  const bool guarded = o.policy == ControlPolicy::guarded;
  const double gamma = o.step_m;
  const Eigen::Index dim = positions.rows();
  const auto p = positions.col(i);
  const int count = partners ? static_cast<int>(partners->size()) : static_cast<int>(positions.cols());
  for (int k = 0; k < count; ++k) {
    const int j = partners ? (*partners)[static_cast<std::size_t>(k)] : k;
    if (j == i) continue;
    const double keep = guarded ? o.safety_distance_m + (j == 0 ? 1.0 : std::sqrt(2.0)) * o.noise_margin_m +
                                      (j == 0 ? o.user_step_m : 0.0)
                                : o.safety_distance_m;
    // The user never steps toward a UAV (static, or walking with its step already in `keep`),
    // so UAV i may use the whole slack.
    const double margin = guarded ? (j == 0 ? gamma : 2.0 * gamma) : 0.0;
    if (clearly_beyond(p.data(), positions.col(j).data(), dim, keep + margin)) continue;
    const double d = (p - positions.col(j)).norm();
    const double g = d - keep;
    if (g >= margin) continue;
    const double share = j == 0 ? 1.0 : 0.5;
    Constraint& c = cs.emplace_back();
    pair_normal(p, positions.col(j), d, i, j, c.n);
    c.g = g;
    c.b = g < 0.0 ? std::min(gamma, -g * share) : -share * g;
  }
}

/// UAV i's active constraints from the boxes; `targets` (D × N, or empty) tells which boxes
/// stand between it and its target (wall following pays only there).
void add_box_constraints(const ControllerOptions& o, const Points& positions, int i, const std::vector<Box>& obstacles,
                         const Points& targets, Vec& gradient, Constraints& cs) {
  const bool guarded = o.policy == ControlPolicy::guarded;
  const double gamma = o.step_m;
  const auto p = positions.col(i);
  for (const Box& box : obstacles) {
    const double l = clearance(p, box, &gradient);
    const double g = l - (o.obstacle_distance_m + (guarded ? o.noise_margin_m : 0.0));
    if (g >= (guarded ? gamma : 0.0)) continue;
    const bool behind = targets.size() == 0 || gradient.dot(targets.col(i - 1) - p) + l < 0.0;
    cs.push_back({gradient, g, g < 0.0 ? std::min(gamma, -g) : -g, behind});
  }
}

}  // namespace

ControllerOptions ControllerOptions::from(const ControlParams& c) {
  ControllerOptions o;
  o.step_m = c.speed * c.dt;
  o.safety_distance_m = c.safety_distance;
  o.obstacle_distance_m = c.obstacle_distance;
  o.policy = c.policy;
  o.noise_margin_m = 5.0 * c.actuation_noise_m;
  return o;
}

Vec nominal_step(const VecRef& estimate, const VecRef& target, double step_m) {
  Vec s(estimate.size());
  nominal_step(estimate, target, step_m, s);
  return s;
}

void nominal_step(const VecRef& estimate, const VecRef& target, double step_m, Eigen::Ref<Vec> out) {
  const double d = (estimate - target).norm();
  if (d <= 0.0) {
    out.setZero();
    return;
  }
  out = -std::min(step_m, d) * (estimate - target) / d;
}

struct Controller::Workspace {
  controller_internal::Constraints constraints;      ///< of the UAV at hand (capacity kept: no allocation once grown)
  std::vector<int> active, bad;  ///< index sets of the projections
  Vec gradient;                  ///< an obstacle's clearance gradient
};

Controller::Controller(const ControllerOptions& options, int uav_count)
    : options_(options), sliding_(static_cast<std::size_t>(uav_count), 0), work_(std::make_unique<Workspace>()) {}
Controller::~Controller() = default;
Controller::Controller(Controller&&) noexcept = default;
Controller& Controller::operator=(Controller&&) noexcept = default;

void Controller::set_targets(const Points* targets) {
  if (!targets) {
    targets_.resize(0, 0);
    return;
  }
  if (targets->cols() != static_cast<Eigen::Index>(sliding_.size()) || targets->rows() > 3 || targets->rows() < 1)
    throw std::invalid_argument("Controller::set_targets: " + std::to_string(targets->rows()) + " × " +
                                std::to_string(targets->cols()) + " targets, expected D × " +
                                std::to_string(sliding_.size()) + " (one column per UAV, D ≤ 3)");
  targets_ = *targets;
}

Points Controller::steps(const Points& nominal, const Points& positions, const std::vector<Box>& obstacles,
                         ControlStats* stats_out) {
  Points out;
  steps(nominal, positions, obstacles, out, stats_out);
  return out;
}

void Controller::steps(const Points& nominal, const Points& positions, const std::vector<Box>& obstacles,
                       Points& steps, ControlStats* stats_out) {
  const ControllerOptions& o = options_;
  const Eigen::Index dim = positions.rows();
  const int uavs = static_cast<int>(nominal.cols());
  const int nodes = static_cast<int>(positions.cols());
  const bool guarded = o.policy == ControlPolicy::guarded;
  const double gamma = o.step_m;
  if (dim > 3) throw std::invalid_argument("Controller::steps: positions have " + std::to_string(dim) +
                                          " rows, at most 3 expected");
  ControlStats stats;
  steps.resize(dim, uavs);
  Workspace& w = *work_;
  Constraints& cs = w.constraints;
  // At most one constraint per other node and per box, so no growth after the first call.
  const std::size_t most = static_cast<std::size_t>(nodes) + obstacles.size();
  cs.reserve(most);
  w.active.reserve(most);
  w.bad.reserve(most);
  // Candidate partners of each UAV: every node, or (large swarms) the neighbours within the
  // activation distance.
  std::vector<std::vector<int>> near;
  if (nodes >= o.neighbour_search_min_nodes)
    partners_within(positions, o.safety_distance_m + o.user_step_m +
                                   (guarded ? std::sqrt(2.0) * o.noise_margin_m + 2.0 * gamma : 0.0),
                    near);
  for (int i = 1; i <= uavs; ++i) {
    cs.clear();
    add_pair_constraints(o, positions, i, near.empty() ? nullptr : &near[static_cast<std::size_t>(i)], cs);
    add_box_constraints(o, positions, i, obstacles, targets_, w.gradient, cs);
    stats.activated += static_cast<int>(cs.size());
    if (cs.empty()) {  // the laws below with no constraint: s, at most γ under `guarded`
      auto u = steps.col(i - 1);
      u = nominal.col(i - 1);
      if (guarded) {
        sliding_[i - 1] = 0;
        const double len = u.norm();
        if (len > o.tolerance && len > gamma) u *= gamma / len;
      }
      if (!u.allFinite()) u.setZero();
      continue;
    }
    const Step s = nominal.col(i - 1);
    signed char side = sliding_[i - 1];
    const bool inline_storage = cs.size() <= static_cast<std::size_t>(kInlineConstraints);
    Step u = guarded ? inline_storage
                           ? guarded_step<kInlineConstraints>(s, cs, gamma, o.tolerance, side, w.active, w.bad, stats)
                           : guarded_step<Eigen::Dynamic>(s, cs, gamma, o.tolerance, side, w.active, w.bad, stats)
             : inline_storage ? paper_step<kInlineConstraints>(s, cs, w.active)
                              : paper_step<Eigen::Dynamic>(s, cs, w.active);
    sliding_[i - 1] = side;
    if (!u.allFinite()) u.setZero();  // cannot happen by construction; never let a NaN through
    steps.col(i - 1) = u;
  }
  if (stats_out) {
    stats_out->activated += stats.activated;
    stats_out->projected += stats.projected;
    stats_out->slides += stats.slides;
    stats_out->stopped += stats.stopped;
  }
}

}  // namespace skein
