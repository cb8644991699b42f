#pragma once
// `skein track` and `skein localize` share their options and outputs (track_command.cpp).
#include "commands.h"

namespace skein::cli {

/// Registers `track` (the EKF) or, with `ml`, `localize` (the ML estimator and the CRLB).
Command add_replay_command(CLI::App& app, bool ml);

}  // namespace skein::cli
