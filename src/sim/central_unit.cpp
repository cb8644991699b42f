#include "skein/sim/central_unit.h"

#include <cmath>
#include <stdexcept>
#include <utility>

#include "skein/sim/reference.h"

namespace skein {

ControllerOptions controller_options(const Scenario& s) {
  ControllerOptions o = ControllerOptions::from(s.control);
  if (s.user_path.moving()) o.user_step_m = s.user_path.speed_mps * s.control.dt;
  return o;
}

CentralUnit::CentralUnit(const Scenario& s, std::unique_ptr<Estimator> estimator,
                         std::unique_ptr<Controller> controller)
    : uav_count_(s.uav_count()),
      target_(s.target),
      obstacles_(s.obstacles),
      estimator_(std::move(estimator)),
      controller_(controller ? std::move(controller) : std::make_unique<Controller>(controller_options(s), s.uav_count())),
      nominal_(s.dimension, s.uav_count()) {
  require_resolved_reference(s, "CentralUnit");
  step_m_ = controller_->options().step_m;
  actuation_noise_m_ = s.control.actuation_noise_m;
}

CentralUnit::~CentralUnit() = default;
CentralUnit::CentralUnit(CentralUnit&&) noexcept = default;
CentralUnit& CentralUnit::operator=(CentralUnit&&) noexcept = default;

void CentralUnit::reset(const Points& launch) {
  if (estimator_) estimator_->reset(launch);
  estimate_ = launch;
  commanded_ = false;
}

const Points& CentralUnit::estimate(const Received& z, const Points& known, const RelativeFrame& frame,
                                    const Vec* user_motion, EstimateInfo* info, EpochPart part) {
  if (!estimator_) throw std::logic_error("CentralUnit::estimate: no estimator");
  const Vec* motion = commanded_ ? user_motion : nullptr;
  if (part.first && part.fraction == 1.0) {
    EstimatorInput in{z, known, frame, commands(), motion};
    estimate_ = estimator_->estimate(in, info);
    return estimate_;
  }
  const Eigen::Index d = known.rows();
  if (part.first) turn_.setIdentity(d, d);
  EstimatorInput in{z, known, frame, nullptr, nullptr, actuation_noise_m_ * std::sqrt(part.fraction)};
  if (commanded_) {
    part_steps_.noalias() = part.fraction * (turn_ * commands_);
    in.commands = &part_steps_;
    if (motion) {
      part_motion_.noalias() = part.fraction * (turn_ * *motion);
      in.user_motion = &part_motion_;
    }
    // The frame this part's prediction turns to: UAV 1's commanded place (predict_positions).
    before_ = estimate_;
    before_.rightCols(uav_count_) += part_steps_;
    if (in.user_motion) before_.col(0) += part_motion_;
    if (const auto turned = relative_frame(before_)) turn_ = turned->rotation * turn_;
  }
  estimate_ = estimator_->estimate(in, info);
  return estimate_;
}

const Points& CentralUnit::command(const Points& estimate, const RelativeFrame& frame, const Points& proximity,
                                   ControlStats* stats) {
  for (Eigen::Index i = 1; i <= uav_count_; ++i)
    nominal_step(estimate.col(i), target_.col(i - 1), step_m_, nominal_.col(i - 1));
  // Commands are expressed in the relative frame; the UAVs share its heading.
  nominal_world_.noalias() = frame.rotation.transpose() * nominal_;
  if (!obstacles_.empty()) {  // the targets where this frame puts them, for the deadlock escape
    frame.to_world(target_, target_world_);
    controller_->set_targets(&target_world_);
  }
  controller_->steps(nominal_world_, proximity, obstacles_, u_, stats);
  commands_.noalias() = frame.rotation * u_;  // what the user sends, in its frame
  commanded_ = true;
  return u_;
}

}  // namespace skein
