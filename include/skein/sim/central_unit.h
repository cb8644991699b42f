#pragma once
// The central unit of a swarm (paper §II–IV; docs/model.md): what the user's device computes
// from what it receives, and nothing else — the side of the closed loop a real swarm runs
// (skein serve), the world side being the swarm itself (sim/swarm.h).
//
// Per epoch k:
//   estimate  θ̂⁽ᵏ⁾ = the estimator (estimation/estimator.h) on z⁽ᵏ⁾, the known nodes, the
//             frame's pose, the steps it sent after k − 1 and a walking user's own step;
//   command   nominal steps s_i from θ̂_i toward θ*_i (control/controller.h, eq. (19)–(20)) in
//             the relative frame, turned into the world by Rᵀ (the UAVs share the frame's
//             heading), made safe there by the controller against the positions on-board
//             proximity sensing gives (d_S, d_O; eq. (21) or the guarded policy): u; the
//             command sent is R u, the step in the relative frame of epoch k.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "skein/control/controller.h"
#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/io/scenario.h"

namespace skein {

/// The controller of a scenario (control block; a walking user's step widens d_S with the user).
ControllerOptions controller_options(const Scenario& scenario);

/// The part of the interval since epoch k − 1 that one update covers: an epoch whose readings
/// carry their own times is estimated in parts, one per time stamp (sim/session.h).
struct EpochPart {
  double fraction = 1.0;  ///< f ∈ [0, 1]: the fractions of one epoch's parts sum to 1
  bool first = true;      ///< the epoch's first part
};

/// Estimator + controller of one swarm (one per flight or Monte Carlo trial).
class CentralUnit {
 public:
  /// `estimator` null: none (the caller supplies the estimates to command(), as the paper's
  /// model does); `controller` null: the scenario's (controller_options).
  CentralUnit(const Scenario& scenario, std::unique_ptr<Estimator> estimator,
              std::unique_ptr<Controller> controller = nullptr);
  ~CentralUnit();
  CentralUnit(CentralUnit&&) noexcept;
  CentralUnit& operator=(CentralUnit&&) noexcept;

  /// Starts a flight at the D × (N+1) launch formation θ⁽⁰⁾ (relative frame): no step sent yet.
  void reset(const Points& launch);

  /// θ̂⁽ᵏ⁾ (D × (N+1), relative frame) from one epoch's measurements `z`, the known nodes
  /// (D × 2), the frame's pose and a walking user's own step since k − 1 (null: none); the
  /// steps sent after k − 1 are the unit's own (none before the first command()).
  /// Precondition: an estimator.
  /// A part (`part`, not the whole step): the steps and the user's step times f, turned by the
  /// frame's turn over the epoch's earlier parts (they were sent in the frame of k − 1), and a
  /// random walk of σ_a √f (EstimatorInput::process_sigma_m, σ_a the scenario's
  /// control.actuation_noise_m), so that the parts compose the whole step's prediction.
  const Points& estimate(const Received& z, const Points& known, const RelativeFrame& frame,
                         const Vec* user_motion = nullptr, EstimateInfo* info = nullptr, EpochPart part = {});

  /// The safe steps for the estimates `estimate` (D × (N+1), relative frame `frame`) against the
  /// `proximity` positions (D × (N+1), world, column 0 the user): D × N in the world, also kept
  /// in the relative frame (commands()). `stats` accumulates the controller's counters.
  const Points& command(const Points& estimate, const RelativeFrame& frame, const Points& proximity,
                        ControlStats* stats = nullptr);

  /// D × N steps of the last command() in its relative frame; null before the first.
  const Points* commands() const { return commanded_ ? &commands_ : nullptr; }
  /// The same steps in the world (the last command()'s return value).
  const Points& commands_world() const { return u_; }
  bool estimating() const { return estimator_ != nullptr; }
  /// The estimator, null if none.
  const Estimator* estimator() const { return estimator_.get(); }
  const Controller& controller() const { return *controller_; }

 private:
  Eigen::Index uav_count_ = 0;
  double step_m_ = 0.0;
  double actuation_noise_m_ = 0.0;
  Eigen::MatrixXd turn_;   ///< the frame's turn over the epoch's parts so far (D × D)
  Points part_steps_;      ///< workspace: a part's steps
  Vec part_motion_;        ///< workspace: a part's user step
  Points before_;          ///< workspace: the estimate before a part, moved by its steps
  Points target_;          ///< D × N targets θ* (relative frame)
  std::vector<Box> obstacles_;  ///< world frame
  std::unique_ptr<Estimator> estimator_;
  std::unique_ptr<Controller> controller_;
  Points estimate_;
  Points nominal_, nominal_world_, u_;  ///< workspaces: nominal steps (relative, world), safe steps
  Points target_world_;    ///< workspace: the targets in the world (Controller::set_targets)
  Points commands_;        ///< R u of the last command()
  bool commanded_ = false;
};

}  // namespace skein
