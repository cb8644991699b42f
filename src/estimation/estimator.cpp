#include "skein/estimation/estimator.h"

namespace skein {

Points predict_positions(const Points& previous, const Points& commands, const Points& known,
                         const Vec* user_motion, Eigen::MatrixXd* rotation) {
  Points p = previous;
  p.rightCols(commands.cols()) += commands;
  if (user_motion) p.col(0) += *user_motion;  // the new frame is centred on the user's new place
  // The new frame: origin the user, +x toward UAV 1's commanded position (and UAV 2 in 3-D).
  const auto frame = relative_frame(p);
  if (frame) p = frame->to_relative(p);
  if (rotation) *rotation = frame ? frame->rotation : Eigen::MatrixXd::Identity(p.rows(), p.rows());
  p.col(0) = known.col(0);
  p.col(1) = known.col(1);
  return p;
}

}  // namespace skein
