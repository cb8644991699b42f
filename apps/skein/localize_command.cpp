// `skein localize LOG --scenario S`: the ML estimator on each epoch of a measurement log, with
// its covariance, 1-σ ellipse and the CRLB at the estimate (sim/replay.h); the options and
// outputs are track's (track_command.cpp).
#include "commands.h"
#include "replay_command.h"

namespace skein::cli {

Command add_localize_command(CLI::App& app) { return add_replay_command(app, true); }

}  // namespace skein::cli
