#pragma once
// The trajectory window's test swarm (window_dense_test.cpp, window_chordal_test.cpp): 6
// nodes that move (so the frame turns: A ≠ I), all pairs measured.
#include <Eigen/Core>
#include <cstdint>
#include <random>

#include "skein/core/frame.h"
#include "skein/estimation/estimator.h"
#include "skein/sensing/measurement.h"

namespace skein::test {

/// Steps `window` (reset() to the launch) through `epochs` epochs of the swarm, then moves
/// every epoch off its optimum by N(0, 0.2²) per coordinate and relinearizes it there.
template <class Window>
void fly_moving_swarm(Window& window, const SensorModel& model, int epochs, std::uint64_t seed) {
  Points nodes(2, 6);
  nodes << 0, 4, 1, 6, -3, 2,  //
      0, 0, 5, 4, 2, -4;
  window.reset(nodes);
  std::mt19937_64 rng(seed);
  Points commands(2, 5);
  commands << 0.3, -0.2, 0.1, 0.2, -0.1,  //
      0.4, 0.1, -0.3, 0.2, 0.1;
  for (int k = 0; k < epochs; ++k) {
    if (k > 0) nodes.rightCols(5) += commands;
    const RelativeFrame frame = *relative_frame(nodes);
    const Points rel = frame.to_relative(nodes);
    Received received;
    receive(measure(rel, all_links(rel, {}), model, rng), received);
    const Points known = rel.leftCols(2);
    const Points sent = k > 0 ? Points(commands) : Points();
    window.step({received, known, frame, k > 0 ? &sent : nullptr});
  }
  std::normal_distribution<double> off(0.0, 0.2);
  for (std::size_t j = 0; j < window.epochs().size(); ++j) {
    Eigen::VectorXd t = window.epochs()[j].theta;
    for (Eigen::Index i = 0; i < t.size(); ++i) t[i] += off(rng);
    window.set(j, t);
  }
  window.relinearize_all();
}

}  // namespace skein::test
