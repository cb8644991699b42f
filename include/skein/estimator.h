#pragma once
// Position estimators of the closed loop (paper §III, eq. (4); DESIGN.md §1 "Estimation").
//
// `crlb` — the paper's estimation model: no measurement is processed; the estimate is the
// truth plus an error drawn from the anchor-free CRLB evaluated at the previous estimate,
//   θ̂⁽ᵏ⁾ = θ⁽ᵏ⁾ + ω,   ω ~ N(0, κ(θ̂⁽ᵏ⁻¹⁾)),   θ̂⁽⁻¹⁾ = θ⁽⁰⁾,
// with the geometry and the LOS flags of θ̂⁽ᵏ⁻¹⁾ (the user has the obstacle map).
// ω = L⁻ᵀ n through the Cholesky factor of J (never J⁻¹). Where J is not positive definite
// its eigenvalues are floored at 1/σ_max² and the step is counted as unobservable.
// The known nodes (user, UAV 1) are returned exactly.
#include <memory>
#include <random>

#include "skein/crlb.h"
#include "skein/frame.h"
#include "skein/measurement.h"
#include "skein/scenario.h"

namespace skein {

/// What an estimator learns about one step.
struct EstimateInfo {
  bool unobservable = false;  ///< J had to be floored (some UAV not fixed by the links)
};

/// The inputs of one estimation step.
struct EstimatorInput {
  const Points& truth;        ///< D × (N+1) true positions, relative frame (oracle estimators only)
  const RelativeFrame& frame; ///< this step's relative frame (world ↔ relative)
};

/// A position estimator of the closed loop. One instance per Monte Carlo trial.
class Estimator {
 public:
  virtual ~Estimator() = default;
  /// Starts a trial at the D × (N+1) relative positions θ⁽⁰⁾.
  virtual void reset(const Points& initial) = 0;
  /// θ̂⁽ᵏ⁾: D × (N+1) in the relative frame (columns 0 and 1 exact).
  virtual Points estimate(const EstimatorInput& in, std::mt19937_64& rng, EstimateInfo* info) = 0;
};

/// The paper's model (`estimator: crlb`).
class CrlbEstimator final : public Estimator {
 public:
  CrlbEstimator(const SensorModel& model, std::vector<Box> obstacles, double sigma_max_m = 100.0);
  void reset(const Points& initial) override;
  Points estimate(const EstimatorInput& in, std::mt19937_64& rng, EstimateInfo* info) override;

 private:
  SensorModel model_;
  std::vector<Box> obstacles_;
  double sigma_max_;
  Points previous_;
  Gauge gauge_;
  Eigen::VectorXd noise_;
};

/// The estimator a scenario asks for.
std::unique_ptr<Estimator> make_estimator(const Scenario& scenario);

}  // namespace skein
