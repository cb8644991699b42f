#pragma once
// `estimator: ml` — the snapshot maximum-likelihood localizer (localizer.h) on each step's
// measurements, started from the previous estimate moved by the commands (a warm start; the
// LOS flags of the links come from that prediction and the obstacle map, never from the
// truth). Its covariance, when asked for, is κ = J(θ̂)⁻¹, the anchor-free CRLB at the estimate.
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
