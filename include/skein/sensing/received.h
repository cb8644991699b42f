#pragma once
// One step's measurements as the central unit receives them (paper §III-A, eq. (8)–(9)): the
// measured pairs with their ranges and bearings in the relative frame, and no LOS flag unless
// the radio itself reports one — a simulated radio reports none. An estimator predicts each
// link's LOS from its own geometry against the obstacle map (with_predicted_los): the
// measurement model's σ0 (NLOS biased or not) depends on it.
//
// The log readers (io/) build these from a radio's readings; the estimators (estimation/)
// take them as their input.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/sensing/measurement.h"

namespace skein {

/// One measured pair as the receiver reports it.
struct ReceivedLink {
  int i = 0;
  int j = 0;
  /// The radio's own LOS (true) / NLOS (false) verdict, when it reports one; empty for a
  /// simulated radio (the estimator predicts the flag).
  std::optional<bool> reported_los;
  /// The range reading's own standard deviation [m] when the radio gives one (Link::sigma_m).
  std::optional<double> sigma_m;
};

/// One step's measurements as an estimator receives them: Measurements without the truth's
/// LOS flags (same link order, same range and bearing layout).
struct Received {
  std::vector<ReceivedLink> links;
  Eigen::VectorXd range;    ///< z of ranging per link [m]; empty without ranging
  Eigen::MatrixXd bearing;  ///< (D−1) × links angles [rad]; empty without bearing
};

/// `z` as a simulated radio delivers it: the LOS flags dropped (no reported flag), into
/// `out` (its storage reused).
void receive(const Measurements& z, Received& out);

/// The Measurements an estimator processes: each link's LOS flag the radio's report where it
/// gives one, otherwise the LOS of the `predicted` geometry (D × (N+1), relative frame)
/// against the obstacle map (world frame, brought over by `frame`); all LOS without obstacles.
Measurements with_predicted_los(const Received& z, const Points& predicted, const RelativeFrame& frame,
                                const std::vector<Box>& obstacles);

}  // namespace skein
