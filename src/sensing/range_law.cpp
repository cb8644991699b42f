// The excess law's standardized density (skein/sensing/range_law.h): q(u), ψ = q'/q in logs
// so that neither the gaussian core nor the exponential tail under- or overflows, and the
// numbers of (p, κ) by quadrature on a grid in κ, computed once per thread, and interpolated.
#include <cmath>
#include <numbers>
#include <unordered_map>
#include <utility>

#include "skein/sensing/range_law.h"

namespace skein::range_law {
namespace {

/// erfcx(w) = e^{w²} erfc(w) for w ≥ 0: directly below 25, its asymptotic series beyond
/// (relative error below 1e-13 there).
double erfcx(double w) {
  if (w < 25.0) return std::exp(w * w) * std::erfc(w);
  const double v = 1.0 / (2.0 * w * w);
  return (1.0 - v * (1.0 - 3.0 * v * (1.0 - 5.0 * v * (1.0 - 7.0 * v)))) / (w * std::sqrt(std::numbers::pi));
}

/// Simpson's rule of f over [a, b] in n (even) panels.
template <class F>
double simpson(const F& f, double a, double b, int n) {
  const double h = (b - a) / n;
  double sum = f(a) + f(b);
  for (int i = 1; i < n; ++i) sum += (i % 2 ? 4.0 : 2.0) * f(a + i * h);
  return sum * h / 3.0;
}

ExcessShape compute_shape(double p, double kappa) {
  ExcessShape out;
  auto integrand = [&](double u) {
    double psi = 0.0;
    const double lq = excess_log_shape(u, p, kappa, &psi);
    return psi * psi * std::exp(lq);
  };
  // The core (the gaussian and the excess's rise) finely, then the exponential tail of rate κ
  // to e^{−60}.
  const double core_end = kappa + 12.0, tail_end = core_end + 60.0 / kappa;
  out.information = simpson(integrand, -12.0, core_end, 2 * static_cast<int>(std::ceil((core_end + 12.0) / 0.01))) +
                    simpson(integrand, core_end, tail_end, 2 * static_cast<int>(std::ceil((tail_end - core_end) * kappa / 0.02)));
  // The mode: a scan for the largest ln q, then bisection on ψ = 0 in its bracket.
  double best = -4.0, best_lq = -INFINITY;
  const double scan_end = 4.0 + std::min(1.0 / kappa, 20.0);
  for (double u = -4.0; u <= scan_end; u += 0.01) {
    const double lq = excess_log_shape(u, p, kappa, nullptr);
    if (lq > best_lq) {
      best_lq = lq;
      best = u;
    }
  }
  double lo = best - 0.01, hi = best + 0.01, psi = 0.0;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    excess_log_shape(mid, p, kappa, &psi);
    (psi > 0.0 ? lo : hi) = mid;
  }
  out.mode = 0.5 * (lo + hi);
  constexpr double kStep = 1e-5;
  double up = 0.0, down = 0.0;
  excess_log_shape(out.mode + kStep, p, kappa, &up);
  excess_log_shape(out.mode - kStep, p, kappa, &down);
  out.curvature = (down - up) / (2.0 * kStep);
  return out;
}

struct PairHash {
  std::size_t operator()(const std::pair<double, double>& k) const {
    return std::hash<double>()(k.first) ^ (std::hash<double>()(k.second) * 0x9e3779b97f4a7c15ULL);
  }
};

}  // namespace

double excess_log_shape(double u, double p, double kappa, double* psi) {
  // ln φ(u) and ln E(u), E(u) = κ e^{κ²/2 − κu} Φ(u − κ), with w = (κ − u)/√2.
  const double log_phi = -0.5 * u * u - 0.5 * std::log(2.0 * std::numbers::pi);
  const double w = (kappa - u) / std::numbers::sqrt2;
  const double log_e = w >= 0.0 ? std::log(kappa) + log_phi + 0.5 * std::log(0.5 * std::numbers::pi) + std::log(erfcx(w))
                                : std::log(0.5 * kappa) + 0.5 * kappa * kappa - kappa * u + std::log(std::erfc(w));
  // q = (1 − p) φ + p E, q' = a φ − p κ E with a = −(1 − p) u + p κ (E' = κ (φ − E)).
  const double a = -(1.0 - p) * u + p * kappa;
  const double log_ratio = log_phi - log_e;  // ln(φ / E)
  if (log_ratio <= 0.0) {
    const double rho = std::exp(log_ratio);
    if (psi) *psi = (a * rho - p * kappa) / ((1.0 - p) * rho + p);
    return log_e + std::log((1.0 - p) * rho + p);
  }
  const double inverse = std::exp(-log_ratio);  // E / φ
  if (psi) *psi = (a - p * kappa * inverse) / ((1.0 - p) + p * inverse);
  return log_phi + std::log((1.0 - p) + p * inverse);
}

ExcessShape excess_shape(double p, double kappa) {
  // Per (p, grid index) and thread: a radio's own σ per reading gives each reading its κ, and
  // one quadrature costs about 0.3 ms.
  thread_local std::unordered_map<std::pair<double, double>, ExcessShape, PairHash> cache;
  constexpr std::size_t kMostShapes = 1 << 14;
  const auto at = [&](double index) -> const ExcessShape& {
    const auto key = std::make_pair(p, index);
    if (const auto it = cache.find(key); it != cache.end()) return it->second;
    if (cache.size() >= kMostShapes) cache.clear();
    return cache.emplace(key, compute_shape(p, std::exp2(index / kExcessGridPerOctave))).first->second;
  };
  const double g = std::log2(kappa) * kExcessGridPerOctave, lo = std::floor(g), w = g - lo;
  const ExcessShape a = at(lo);  // a copy: the second look-up may clear the cache
  const ExcessShape& b = at(lo + 1.0);
  ExcessShape out;
  out.information = (1.0 - w) * a.information + w * b.information;
  out.mode = (1.0 - w) * a.mode + w * b.mode;
  out.curvature = (1.0 - w) * a.curvature + w * b.curvature;
  return out;
}

}  // namespace skein::range_law
