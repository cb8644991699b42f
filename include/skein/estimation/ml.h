#pragma once
// `estimator: ml` — the snapshot maximum-likelihood localizer (localizer.h) on each step's
// measurements, started from the previous estimate moved by the commands (a warm start; the
// LOS flags of the links come from that prediction and the obstacle map, never from the
// truth). Its covariance, when asked for, is κ = J(θ̂)⁻¹, the anchor-free CRLB at the estimate.
//
// Range-only at high noise no snapshot estimator flies the loop: one epoch's likelihood is far
// from its asymptotic regime (σ = σ0 d is 8.8 m at 45 m for σ0 = 0.2), its maximum folds, and
// the formation does not converge (docs/model.md, "Estimation", has the measurements). There
// a tracker (ekf, smoother) is the estimator to use; snapshot_ml_caveat() says so.
#include <optional>
#include <string>
#include <vector>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/sensing/measurement.h"

namespace skein {

struct MlOptions {
  /// Compute κ at each estimate (node_covariance()); n³ per step for n unknowns, so off by
  /// default in the loop, where nothing reads it.
  bool covariance = false;
};

/// The largest LOS ranging σ0 at which the snapshot ML flies a range-only loop without a
/// caveat (0.15: σ_sh ≈ 1.3 dB at α = 2; docs/model.md measures 0.13 and 0.20).
inline constexpr double kSnapshotMlMaxSigma0 = 0.15;

/// Why the snapshot ML should not fly the loop under `model` (range-only with σ0_los above
/// kSnapshotMlMaxSigma0), as a sentence naming σ0 and the trackers; empty otherwise.
std::optional<std::string> snapshot_ml_caveat(const SensorModel& model);

/// The shortest lone range's ML, as a fraction of its reading, at which the exact likelihood
/// of the gaussian RSS law passes without a caveat (σ0 ≈ 0.14).
inline constexpr double kRangeShorteningMin = 0.98;

/// Why the exact likelihood of `model` reads ranges short (the gaussian law with σ = σ0 d: a
/// lone range's ML is 2z / (1 + √(1 + 4σ0²)), docs/model.md), as a sentence naming the factor
/// and the unbiased alternatives, when that factor falls below kRangeShorteningMin; empty
/// otherwise. It concerns the estimators of the exact likelihood: ml and smoother.
std::optional<std::string> range_shortening_caveat(const SensorModel& model);

class MlEstimator final : public Estimator {
 public:
  MlEstimator(const SensorModel& model, std::vector<Box> obstacles, const MlOptions& options = {});
  void reset(const Points& initial) override;
  Points estimate(const EstimatorInput& in, EstimateInfo* info = nullptr) override;
  /// κ_n at the last estimate; empty unless MlOptions::covariance.
  Eigen::MatrixXd node_covariance(int n) const override;

 private:
  SensorModel model_;
  std::vector<Box> obstacles_;
  MlOptions options_;
  Points previous_;
  Gauge gauge_;
  Eigen::MatrixXd covariance_;  ///< gauge.size², empty unless options_.covariance
};

}  // namespace skein
