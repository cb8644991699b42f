#pragma once
// The paper's estimation model (paper §IV-B; `estimator: paper`, alias `crlb`): no
// measurement is processed; the estimate is the truth plus an error drawn from the
// anchor-free CRLB evaluated at the previous estimate,
//   θ̂⁽ᵏ⁾ = θ⁽ᵏ⁾ + ω,   ω ~ N(0, κ(θ̂⁽ᵏ⁻¹⁾)),   θ̂⁽⁻¹⁾ = θ⁽⁰⁾,
// with the geometry and the LOS flags of θ̂⁽ᵏ⁻¹⁾ (the user has the obstacle map).
// ω = L⁻ᵀ n through the Cholesky factor of J (never J⁻¹). Where J is not positive definite
// its eigenvalues are floored at 1/σ_max² and the step is counted as unobservable.
// The known nodes (user, UAV 1) are returned exactly.
//
// It needs the truth, so it is not an Estimator (estimator.h) of the measurements: it is an
// oracle with its own small interface, which the simulator feeds with the true positions.
#include <Eigen/Core>
#include <memory>
#include <random>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/sensing/measurement.h"

namespace skein {

class SupernodalCholesky;
class FisherFactor;

struct PaperModelOptions {
  double sigma_max_m = CrlbOptions{}.sigma_max_m;  ///< eigenvalue floor 1/σ_max² of J
  /// Links of the previous estimate shorter than this [m] are left out of J (the simulator
  /// sets d_S/2: shorter estimated links are artifacts of the previous draw).
  double min_link_m = 1e-9;
  /// From this length of θ, when at most a quarter of the pairs measure, ω is drawn through
  /// the sparse supernodal factor of J. Lower than the bound's crossover
  /// (CrlbOptions::sparse_min_parameters): a draw needs the factor only, no selected inverse.
  int sparse_min_parameters = 400;
};

class PaperModel {
 public:
  PaperModel(const SensorModel& model, std::vector<Box> obstacles, const PaperModelOptions& options = {});
  ~PaperModel();
  PaperModel(PaperModel&&) noexcept;
  PaperModel& operator=(PaperModel&&) noexcept;

  /// Starts a trial at the D × (N+1) relative positions θ⁽⁰⁾.
  void reset(const Points& initial);
  /// θ̂⁽ᵏ⁾ = θ⁽ᵏ⁾ + ω from the true relative positions `truth`; `frame` maps the previous
  /// estimate into the obstacle map (its LOS flags).
  Points draw(const Points& truth, const RelativeFrame& frame, std::mt19937_64& rng, EstimateInfo* info = nullptr);
  /// The same into `out` (its storage reused; not aliasing `truth`). No allocation from the
  /// second step on for a swarm with all pairs in range.
  void draw(const Points& truth, const RelativeFrame& frame, std::mt19937_64& rng, Points& out,
            EstimateInfo* info = nullptr);
  /// Node n's D × D block of the κ the last draw used (κ(θ̂⁽ᵏ⁻¹⁾), floored as the draw floors
  /// it; zero rows and columns for its known coordinates), as Estimator::node_covariance gives
  /// an estimator's. Empty before the first draw and on the sparse path, whose factor serves
  /// samples only. The first call after a draw inverts the factor (n³/3 flops), the next
  /// ones read the inverse.
  Eigen::MatrixXd node_covariance(int n) const;

 private:
  SensorModel model_;
  std::vector<Box> obstacles_;
  PaperModelOptions options_;
  Points previous_;
  Gauge gauge_;
  Eigen::VectorXd noise_;
  // Workspaces kept across steps: the links, the previous estimate in the world, J's dense
  // factor, ω.
  std::vector<Link> links_;
  Points previous_world_;
  std::unique_ptr<FisherFactor> dense_;
  bool dense_drawn_ = false;  ///< the last draw went through dense_
  /// R with κ = Rᵀ R of the last dense draw, computed by the first node_covariance() after it.
  mutable Eigen::MatrixXd covariance_factor_;
  Eigen::VectorXd omega_;
  /// Range-limited large swarms: a supernodal sparse Cholesky (CHOLMOD, sparse.h) kept between
  /// steps, its symbolic analysis reused while J's pattern stays the same.
  std::unique_ptr<SupernodalCholesky> sparse_;
};

}  // namespace skein
