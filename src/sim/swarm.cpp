#include "skein/sim/swarm.h"

#include <utility>

#include "skein/io/readings.h"

namespace skein {

std::mt19937_64 trial_rng(std::uint64_t seed, int trial) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(trial), 0x5eedu};
  return std::mt19937_64(seq);
}

Swarm::Swarm(const Scenario& s, int trial)
    : obstacles_(s.obstacles),
      user_path_(s.user_path),
      dt_(s.control.dt),
      actuation_noise_m_(s.control.actuation_noise_m),
      rng_(trial_rng(s.simulation.seed, trial)),
      sensor_(SensorModel::from(s.sensing)),
      world_(s.with_user(s.start)),
      frame_(*relative_frame(world_)) {
  locate();
}

void Swarm::locate() {
  // UAV 1 cannot reach the user under the constraints; if it did, keep the last frame.
  if (relative_frame(world_, next_frame_)) std::swap(frame_, next_frame_);
  frame_.to_relative(world_, truth_);
}

void Swarm::link() { links_within(world_, obstacles_, sensor_.max_range_m, links_); }

void Swarm::measure() {
  // Measured in the relative frame (the swarm shares its heading), with the true LOS flags;
  // delivered without them.
  z_ = skein::measure(truth_, links_, sensor_, rng_);
  receive(z_, received_);
  // The known nodes exactly as the user knows them: its baseline d₁ to UAV 1, nothing else.
  known_ = known_nodes(static_cast<int>(truth_.rows()), truth_(0, 1));
}

void Swarm::move(const Points& u) {
  const Eigen::Index n = u.cols();
  world_.rightCols(n) += u;
  if (actuation_noise_m_ > 0.0) {
    std::normal_distribution<double> n01;
    for (Eigen::Index c = 1; c < world_.cols(); ++c)
      for (Eigen::Index d = 0; d < world_.rows(); ++d) world_(d, c) += actuation_noise_m_ * n01(rng_);
  }
  if (user_path_.moving()) {  // the user walks on; it knows its own step
    const Vec next = user_path_.at(static_cast<double>(k_ + 1) * dt_);
    user_motion_ = frame_.rotation * (next - world_.col(0));
    world_.col(0) = next;
  }
  ++k_;
  locate();
}

}  // namespace skein
