// The snapshot localizer's repairs after the first Levenberg–Marquardt run (step 2 of
// skein/estimation/localizer.h, which has the mathematics): graduated robust runs for bearing
// outliers, restarts of sparse range graphs and the repair of folds.
#include "estimation/localizer_internal.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>
#include <vector>

#include "skein/sensing/observation.h"

namespace skein {
namespace localizer {
namespace {

/// The graduated robust run's Cauchy scale, in units of the nominal one.
constexpr double kWideScale = 8.0;
/// A fold repair is handed to LM when it lowers the moved nodes' links' cost by more than this.
constexpr double kFoldGain = 0.5;

constexpr std::size_t kNeighbours = 4;  ///< mirror anchors: a UAV's nearest ranged neighbours

/// The ranged terms touching each of the `m` nodes.
std::vector<std::vector<std::size_t>> ranged_terms(const std::vector<Term>& terms, int m) {
  std::vector<std::vector<std::size_t>> touching(static_cast<std::size_t>(m));
  for (std::size_t t = 0; t < terms.size(); ++t) {
    if (!terms[t].ranged) continue;
    touching[static_cast<std::size_t>(terms[t].i)].push_back(t);
    touching[static_cast<std::size_t>(terms[t].j)].push_back(t);
  }
  return touching;
}

/// The fold repair of one group: UAV a alone (b = −1) or with its nearest neighbour b, tried
/// at its mirror images across the lines (planes) through pairs (triples) of `near` (a's
/// neighbours by distance, the partner left out) and, a pair in 2-D, turned about its
/// midpoint; moved to the best one when that lowers the cost of the group's links by more
/// than `gain`. Returns whether it moved. Always inlined into repair_folds' node loop, so that
/// the compiler optimizes its loops as the inner loops they are: with GCC's default contraction
/// of a·b + c into fused multiply-adds (-ffp-contract=fast), the last bits of the mirror images
/// depend on where they are compiled.
[[gnu::always_inline]] inline bool repair_group(Points& x, const std::vector<Term>& terms, const Gauge& gauge,
                                                double gain, const std::vector<std::vector<std::size_t>>& touching,
                                                const std::vector<std::pair<double, int>>& near, int a, int b) {
  const Eigen::Index dim = gauge.dimension;
  const std::size_t first = b >= 0 ? 1 : 0;  // the partner is not a mirror anchor
  const std::size_t k = std::min(near.size(), first + kNeighbours);
  if (k < first + static_cast<std::size_t>(dim)) return false;
  // Cost of the links touching the nodes of the group (each link once), at x.
  auto group_cost = [&](int ga, int gb) {
    double total = 0.0;
    for (int g = 0; g < (gb < 0 ? 1 : 2); ++g)
      for (std::size_t t : touching[static_cast<std::size_t>(g == 0 ? ga : gb)]) {
        const Term& term = terms[t];
        if (g == 1 && (term.i == ga || term.j == ga)) continue;  // counted with the first
        add_cost(term, x, total);
      }
    return std::isfinite(total) ? total : std::numeric_limits<double>::infinity();
  };
  const SmallVec original_a = x.col(a);
  const SmallVec original_b = b >= 0 ? SmallVec(x.col(b)) : SmallVec();
  const double current = group_cost(a, b);
  double best = current;
  SmallVec best_a = original_a, best_b = original_b;
  // Evaluates the group at the images of the original positions under p ↦ f(p).
  auto try_map = [&](const auto& f) {
    for (int g = 0; g < (b < 0 ? 1 : 2); ++g) {
      const int node = g == 0 ? a : b;
      const SmallVec& p = g == 0 ? original_a : original_b;
      SmallVec q = f(p);
      for (Eigen::Index c = gauge.free[node]; c < dim; ++c) q[c] = p[c];  // gauge-fixed stay
      x.col(node) = q;
    }
    const double cost = group_cost(a, b);
    if (cost < best) {
      best = cost;
      best_a = x.col(a);
      if (b >= 0) best_b = x.col(b);
    }
  };
  auto try_mirror = [&](const SmallVec& anchor_point, SmallVec normal) {
    const double len = normal.norm();
    if (!(len > 1e-9)) return;
    normal /= len;
    try_map([&](const SmallVec& p) -> SmallVec { return p - 2.0 * (p - anchor_point).dot(normal) * normal; });
  };
  for (std::size_t i = first; i < k; ++i)
    for (std::size_t j = i + 1; j < k; ++j) {
      const SmallVec pa = x.col(near[i].second), pb = x.col(near[j].second);
      if (dim == 2) {
        SmallVec normal(2);
        normal << pa[1] - pb[1], pb[0] - pa[0];
        try_mirror(pa, normal);
      } else {
        for (std::size_t l = j + 1; l < k; ++l) {
          const Eigen::Vector3d u = pb - pa, v = x.col(near[l].second) - pa;
          try_mirror(pa, SmallVec(u.cross(v)));
        }
      }
    }
  if (b >= 0 && dim == 2) {  // the pair turned about its midpoint (a swap at 180°)
    const SmallVec mid = 0.5 * (original_a + original_b);
    for (int quarter = 1; quarter <= 3; ++quarter) {
      const double c = quarter == 2 ? -1.0 : 0.0, sn = quarter == 1 ? 1.0 : (quarter == 3 ? -1.0 : 0.0);
      try_map([&](const SmallVec& p) -> SmallVec {
        SmallVec q(2);
        q << mid[0] + c * (p[0] - mid[0]) - sn * (p[1] - mid[1]), mid[1] + sn * (p[0] - mid[0]) + c * (p[1] - mid[1]);
        return q;
      });
    }
  }
  const bool better = best < current - gain;
  x.col(a) = better ? best_a : original_a;
  if (b >= 0) x.col(b) = better ? best_b : original_b;
  return better;
}

/// Fold repair of range data: each UAV, alone and with its nearest neighbour, is tried at its
/// mirror images across the lines (2-D) or planes (3-D) through pairs (triples) of its
/// `kNeighbours` nearest other ranged neighbours — the flip ambiguities that trap
/// Levenberg–Marquardt in a local minimum — and (2-D) the pair turned by 90°, 180°, 270°
/// about its midpoint (a pair twisted against its surroundings, the other local minimum
/// seen in the Monte Carlo); it is moved to the best one when that lowers the
/// cost of the moved nodes' links by more than `gain` (repair_group). Returns whether a node
/// moved (the caller then runs LM again and keeps the result only if its cost is lower).
bool repair_folds(Points& x, const std::vector<Term>& terms, const Gauge& gauge, double gain) {
  const int m = gauge.node_count();
  const std::vector<std::vector<std::size_t>> touching = ranged_terms(terms, m);
  bool moved = false;
  std::vector<std::pair<double, int>> near;
  for (int n = 0; n < m; ++n) {
    if (gauge.free[n] == 0 || touching[static_cast<std::size_t>(n)].size() < static_cast<std::size_t>(gauge.dimension))
      continue;
    near.clear();
    for (std::size_t t : touching[static_cast<std::size_t>(n)]) {
      const int o = terms[t].i == n ? terms[t].j : terms[t].i;
      near.emplace_back((x.col(o) - x.col(n)).squaredNorm(), o);
    }
    std::sort(near.begin(), near.end());
    for (int size : {1, 2}) {
      if (size == 2 && (near.empty() || gauge.free[near[0].second] == 0)) continue;
      if (repair_group(x, terms, gauge, gain, touching, near, n, size == 2 ? near[0].second : -1)) {
        moved = true;
        break;
      }
    }
  }
  return moved;
}

/// The acceptance test of every repair: `run` replaces `chosen` when its cost is lower (by
/// more than 1e-9 relative); with `keep_start` chosen's start stays (an unobservable UAV
/// falls back to it). Returns whether `run` was kept.
bool keep_better(Run& chosen, Run&& run, bool keep_start) {
  if (!(run.cost < chosen.cost - 1e-9 * std::abs(chosen.cost))) return false;
  if (keep_start) run.start = chosen.start;
  chosen = std::move(run);
  return true;
}

/// Whether `at` leaves more bearings beyond the robust loss's scale than gaussian noise would:
/// three times the expected count L·erfc(s/√2), at least one. (Any one beyond the scale would
/// trigger it for every large swarm: 14 of 5050 angles lie beyond 3σ by chance.)
bool has_bearing_outlier(const Problem& p, const Points& at) {
  int beyond = 0, angles = 0;
  for (std::size_t l = 0; l < p.z.links.size(); ++l) {
    if (!p.usable.bearing[l]) continue;
    const Vec phi = bearing_angles(at.col(p.z.links[l].i), at.col(p.z.links[l].j));
    for (Eigen::Index a = 0; a < phi.size(); ++a) {
      ++angles;
      if (std::abs(wrap_angle(p.z.bearing(a, static_cast<Eigen::Index>(l)) - phi[a])) >
          p.options.robust_scale * p.model.sigma_bearing_rad)
        ++beyond;
    }
  }
  const double expected = angles * std::erfc(p.options.robust_scale / std::numbers::sqrt2);
  return beyond > 0 && beyond > 3.0 * expected;
}

/// Robust bearings, graduated non-convexity: from a start far from the truth the Cauchy loss
/// at its nominal scale can lock onto a wrong basin (inlier links treated as outliers); on
/// has_bearing_outlier(), LM again with a kWideScale× wider scale, then at the nominal one from
/// there.
void graduated_robust_run(Problem& p, Solve& solve, Run& chosen, const Points& init) {
  const LocalizerOptions& o = p.options;
  if (!(p.model.bearing() && o.robust && o.graduated_robust && !p.terms.empty() &&
        has_bearing_outlier(p, chosen.estimate)))
    return;
  p.widening = kWideScale * kWideScale;  // multiplies the Cauchy b = scale²
  Points wide = solve(init).estimate;
  p.widening = 1.0;
  Run run = solve(std::move(wide));
  run.iterations += chosen.iterations;
  keep_better(chosen, std::move(run), true);
}

/// Heavy-tailed ranges (the Student-t and the excess laws), graduated non-convexity: the first run starts
/// where every range pulls, outliers too, and the t loss — not convex — keeps the basin they
/// chose. So LM runs again from the start with every spread widened kGncWidenings[0]× (nearly
/// the gaussian fit), then narrowed step by step to the law's, each from the last estimate;
/// kept when its cost at the law's spread is lower.
void graduated_range_run(Problem& p, Solve& solve, Run& chosen, const Points& init) {
  constexpr double kGncWidenings[] = {16.0, 8.0, 4.0, 2.0, 1.0};
  const bool heavy = p.model.noise == RangingNoise::student_t || p.model.noise == RangingNoise::excess;
  if (!p.model.ranging() || !heavy || p.terms.empty()) return;
  Points x = init;
  int iterations = 0;
  Run run;
  for (double w : kGncWidenings) {
    p.range_widening = w;
    run = solve(std::move(x));
    iterations += run.iterations;
    x = run.estimate;
  }
  run.iterations = iterations;
  keep_better(chosen, std::move(run), true);
}

/// Whether more than a tenth of the node pairs lack a usable range.
bool sparse_ranges(const Problem& p) {
  std::size_t ranges = 0;
  for (char c : p.usable.range) ranges += c ? 1u : 0u;
  const int count = p.gauge.node_count();
  const std::size_t pairs = static_cast<std::size_t>(count) * static_cast<std::size_t>(count - 1) / 2;
  return 10 * ranges < 9 * pairs;
}

/// Sparse range graphs fold easily (a ring with missing chords): restarts from SMACOF of
/// random positions (without a caller's start). A few skipped ranges (negative z of the
/// gaussian law at the paper's noise) do not make a graph sparse.
void restarts(const Problem& p, Solve& solve, Run& chosen, bool have_initial) {
  if (have_initial || !p.model.ranging() || p.options.restarts <= 0 || !sparse_ranges(p)) return;
  for (int k = 0; k < p.options.restarts; ++k) keep_better(chosen, solve(random_start(p, k)), false);
}

/// Folds (ranging only): single UAVs and pairs moved to their flip images where that pays,
/// then LM, for up to fold_repair_rounds rounds while they lower the cost.
void fold_repair(const Problem& p, Solve& solve, Run& chosen) {
  const LocalizerOptions& o = p.options;
  if (p.model.model != SensingModel::ranging || o.fold_repair_rounds <= 0 ||
      p.gauge.node_count() > o.fold_repair_max_nodes)
    return;
  for (int round = 0; round < o.fold_repair_rounds; ++round) {
    Points y = chosen.estimate;
    if (!repair_folds(y, p.terms, p.gauge, kFoldGain)) break;
    if (!keep_better(chosen, solve(std::move(y)), true)) break;
  }
}

}  // namespace

/// Stage "repair" of the first run `chosen` (from the start `init`), each candidate kept only
/// when keep_better(): graduated robust runs (bearings, heavy-tailed ranges), restarts of
/// sparse range graphs, fold repair.
Run repair(Problem& p, Solve& solve, Run chosen, const Points& init, bool have_initial) {
  graduated_robust_run(p, solve, chosen, init);
  graduated_range_run(p, solve, chosen, init);
  restarts(p, solve, chosen, have_initial);
  fold_repair(p, solve, chosen);
  return chosen;
}

}  // namespace localizer
}  // namespace skein
