#pragma once
// The simulated swarm: the world side of the closed loop (paper §II–III; docs/model.md) —
// what a real swarm is, against the central unit (sim/central_unit.h) that only receives.
//
//   locate    the relative frame of the true positions (origin the user, +x toward UAV 1;
//             kept when UAV 1 is on the user) and θ⁽ᵏ⁾, the true positions in it;
//   link      the pairs within the sensing range with their true LOS flags;
//   measure   z⁽ᵏ⁾ drawn at θ⁽ᵏ⁾ with the true LOS flags (the swarm shares the frame's heading),
//             delivered without them, with the known nodes (the user's baseline to UAV 1);
//   move      the UAVs execute the world steps u as u + N(0, σ_a² I); a walking user steps
//             along its path and knows its own step, R (p₀⁽ᵏ⁺¹⁾ − p₀⁽ᵏ⁾) in the frame of k.
// One generator per trial drives every draw, in this order: measurements, then actuation.
#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <vector>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/io/scenario.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// Trial m's generator: a function of (seed, m) only.
std::mt19937_64 trial_rng(std::uint64_t seed, int trial);

class Swarm {
 public:
  /// The launch formation of `scenario`, trial `trial`'s generator; epoch 0 located.
  /// Precondition: validate_navigation (io/scenario.h) passed.
  Swarm(const Scenario& scenario, int trial);

  /// This epoch's frame and true relative positions (after construction or move()).
  void locate();
  /// This epoch's true links (within the sensing range, true LOS).
  void link();
  /// This epoch's measurements on the links of link(), as the central unit receives them.
  void measure();
  /// Executes the D × N world steps `u` with actuation noise; the user walks; next epoch.
  void move(const Points& u);

  int k() const { return k_; }
  /// D × (N+1) true positions in the world (column 0 the user).
  const Points& world() const { return world_; }
  const RelativeFrame& frame() const { return frame_; }
  const Points& truth() const { return truth_; }
  const std::vector<Link>& links() const { return links_; }
  /// The measurements of measure() (without LOS flags) and the known nodes (D × 2).
  const Received& received() const { return received_; }
  const Points& known() const { return known_; }
  /// A walking user's own step since k − 1 in the frame of k − 1; null at k = 0 or static.
  const Vec* user_motion() const { return k_ > 0 && user_path_.moving() ? &user_motion_ : nullptr; }
  std::mt19937_64& rng() { return rng_; }

 private:
  std::vector<Box> obstacles_;
  UserPath user_path_;
  double dt_ = 0.0;
  double actuation_noise_m_ = 0.0;
  std::mt19937_64 rng_;
  SensorModel sensor_;
  Points world_, truth_, known_;
  RelativeFrame frame_, next_frame_;
  std::vector<Link> links_;
  Measurements z_;
  Received received_;
  Vec user_motion_;
  int k_ = 0;
};

}  // namespace skein
