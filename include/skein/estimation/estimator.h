#pragma once
// The estimator interface of the closed loop (paper §III, eq. (4); docs/model.md).
//
// At each step k a position estimator receives what a real central unit (the user) has:
//   - the step's measurements z⁽ᵏ⁾ (sensing/received.h: ranges, bearings per measured pair,
//     relative frame), with no LOS flag unless the radio itself reports one (a simulated radio
//     reports none), so an estimator predicts each link's LOS from its own geometry and the
//     obstacle map;
//   - the known nodes: the user at the origin and UAV 1 at (d1, 0[, 0]) — the frame's only
//     known, learnt from the user's baseline ranging to UAV 1;
//   - the frame's pose in the obstacle map (the user's own position and its heading toward
//     UAV 1, its heading reference): used only to bring the map into the relative frame
//     for the LOS prediction, never a UAV's position;
//   - the commands it sent at k − 1 and, for a walking user, its own step since k − 1.
// Never the truth. At the start of a trial reset() gives the launch formation θ⁽⁰⁾ (the user
// knows where it launched the swarm: the paper's θ̂⁽⁻¹⁾ = θ⁽⁰⁾).
//
// The estimators: `ml` (ml.h: the snapshot maximum-likelihood localizer on each step), `ekf`
// (ekf.h: an iterated EKF in information form) and `smoother` (smoother.h: a fixed-lag
// smoother over a window of epochs). The paper's own estimation model is not an estimator of
// the measurements but an oracle fed with the truth (paper_model.h).
#include <Eigen/Core>
#include <optional>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/sensing/measurement.h"
#include "skein/sensing/received.h"

namespace skein {

/// What an estimator learns about one step.
struct EstimateInfo {
  bool unobservable = false;  ///< some UAV was not fixed by this step's links
};

/// The inputs of one estimation step (see the header).
struct EstimatorInput {
  const Received& z;            ///< this step's measurements (relative frame)
  const Points& known;          ///< D × 2: the user (origin) and UAV 1 at (d1, 0[, 0])
  const RelativeFrame& frame;   ///< the frame's pose in the obstacle map (LOS prediction only)
  const Points* commands = nullptr;  ///< D × N steps sent at k − 1 (previous frame); null at k = 0
  /// A walking user's own step since k − 1 in the previous frame (it knows where it walks);
  /// null for a static user. The prediction moves the origin by it.
  const Vec* user_motion = nullptr;
  /// The σ of each UAV's random walk since k − 1 [m], where the step's length varies (an
  /// asynchronous log: q √Δt for a process noise q [m/√s]); empty: the estimator's σ_a per
  /// step.
  std::optional<double> process_sigma_m = std::nullopt;
};

/// A position estimator of the closed loop. One instance per Monte Carlo trial.
class Estimator {
 public:
  virtual ~Estimator() = default;
  /// Starts a trial at the D × (N+1) launch formation θ⁽⁰⁾ (relative frame).
  virtual void reset(const Points& initial) = 0;
  /// θ̂⁽ᵏ⁾: D × (N+1) in the relative frame, columns 0 and 1 the known nodes.
  virtual Points estimate(const EstimatorInput& in, EstimateInfo* info = nullptr) = 0;
  /// Node n's D × D covariance at the last estimate (zero rows and columns for its known
  /// coordinates); an empty matrix if the estimator keeps none.
  virtual Eigen::MatrixXd node_covariance(int /*n*/) const { return {}; }
};

/// θ̂⁽ᵏ⁻¹⁾ moved by the commands and turned into the frame that UAV 1's commanded position
/// defines, with the known nodes of `known` (D × ≥2: user, UAV 1) put in place:
///   p_i⁻ = R (p_i + u_i − m),   m the user's own step (0 for a static user),
/// R that frame's rotation (identity where it is undefined). `rotation` (optional): R, D × D,
/// so that each UAV's predicted position is affine in its previous one, ∂p_i⁻/∂p_i = R.
Points predict_positions(const Points& previous, const Points& commands, const Points& known,
                         const Vec* user_motion = nullptr, Eigen::MatrixXd* rotation = nullptr);

}  // namespace skein
