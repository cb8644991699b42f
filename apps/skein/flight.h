#pragma once
// The flight as a film (`skein simulate --animate`, `skein track --animate`; docs/cli.md):
// flight.csv, the frames' data in the world frame, which `skein_plot.py flight` draws into
// flight.gif (and flight.mp4 when ffmpeg is on PATH).
//
// Frames are the steps k = 0, n, 2n, … and the last one, n = --animate-every. Without it a
// simulation takes n = ⌈K / kFilmFrames⌉ (at most kFilmFrames + 2 frames); a log, whose length
// is known only at its end, starts at n = 1 and doubles n whenever more than kFilmFrames + 1
// frames are kept (dropping the frames off the new stride), so any log gives at most
// kFilmFrames + 2 frames.
//
// flight.csv: one row per (frame, node), nodes in order, uav = 0 the user; the columns of
// flight_header(). Positions and targets are in the world: p = Rᵀ θ + p_0 with the step's
// relative frame (R, p_0), and a covariance Σ_w = Rᵀ Σ R. Cells with nothing to say are empty:
// the truth of a log, the covariance of an estimator that keeps none, the user's covariance and
// target, the formation RMSE of a log.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "skein/core/geometry.h"
#include "skein/io/scenario.h"
#include "skein/sim/replay.h"
#include "skein/sim/simulator.h"

namespace skein::cli {

/// The default film's frame count (without --animate-every).
inline constexpr int kFilmFrames = 150;
/// Frames per second of the film.
inline constexpr int kFilmFps = 15;

/// The header of flight.csv in dimension D (2-D / 3-D):
///   k, t_s                 step and time t = k Δt [s]
///   uav                    0 the user, 1..N the UAVs
///   x, y[, z]              true position [m] (empty for a log)
///   x_est, y_est[, z_est]  estimated position [m] (the user: its frame's origin)
///   cov_xx, cov_xy, cov_yy[, cov_xz, cov_yz, cov_zz]  world covariance of the estimate [m²]
///   sigma_major_m, sigma_minor_m, ellipse_angle_rad   its 1-σ ellipse (xy block; angle from +x)
///   x_target, y_target[, z_target]  the target where the step's frame puts it [m]
///   formation_rmse_m       (1/N) Σ_i ‖θ_i − θ*_i‖ of the step (empty for a log)
std::string flight_header(int dimension);

/// Chooses the film's frames among the steps offered in order (see the header) and keeps
/// their rows.
class FilmFrames {
 public:
  /// `every` > 0: a fixed stride; 0: the doubling stride of a log.
  explicit FilmFrames(int every);
  /// Step k's rows, steps offered in increasing k: kept when k is on the stride, else held as
  /// the last step's (replaced by the next one offered).
  void add(int k, std::string rows);
  /// The CSV: the header and the kept frames' rows, the last step's included.
  std::string csv(int dimension) const;
  /// How many frames csv() holds.
  int frames() const;

 private:
  int every_;
  bool doubling_;
  std::map<int, std::string> kept_;
  int last_k_ = -1;
  std::string last_rows_;
};

/// flight.csv of a simulation's recorded trajectory (trial 0); `every` 0: ⌈K / kFilmFrames⌉.
std::string flight_csv(const Trajectory& t, const Scenario& s, int every);

/// The rows of one tracked epoch: estimates and covariances mapped to the world with the
/// epoch's pose, the user at the pose's origin, the scenario's targets, no truth.
std::string flight_rows(const EpochEstimate& e, const Scenario& s);

/// Runs `skein_plot.py flight` on `csv`: flight.gif beside it, and flight.mp4 when ffmpeg is
/// on PATH.
void plot_flight(const std::filesystem::path& csv, const Scenario& s, const std::string& title);

}  // namespace skein::cli
