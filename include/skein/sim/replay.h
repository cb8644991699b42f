#pragma once
// Logs of the closed loop and estimation over logs (docs/logs.md).
//
// LoopLogWriter writes what a ClosedLoop's estimator received, step by step, as the
// measurement and command logs of io/measurement_log.h. track() runs the EKF
// (estimation/ekf.h) over a measurement log (and its command log), started as the closed loop
// starts it: reset() with the scenario's launch formation in the launch frame, then one
// estimate per epoch from the EstimatorInput the epoch carries — with the commands sent after
// the previous epoch (zero for a UAV without a row; none without a command log: the UAVs were
// told to hold) and a walking user's own step. On a log written by LoopLogWriter it gives the
// in-loop EKF's estimates bit for bit. localize() runs the snapshot ML localizer
// (estimation/ml.h) on each epoch alone, with the CRLB at its estimate (bounds/crlb.h).
#include <Eigen/Core>
#include <functional>
#include <iosfwd>
#include <limits>
#include <vector>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/io/measurement_log.h"
#include "skein/io/readings.h"
#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"

namespace skein {

/// Writes a closed loop's logs: call write() at every step k = 0..K (SimulationOptions::on_step).
class LoopLogWriter {
 public:
  LoopLogWriter(std::ostream& measurements, std::ostream& commands, LogWriterOptions options = {});
  /// Step k: its measurements, baseline and pose, and (k > 0) the commands sent after k − 1
  /// with a walking user's own step. t = k Δt.
  void write(const ClosedLoop& loop);

 private:
  MeasurementLogWriter measurements_;
  CommandLogWriter commands_;
};

/// The 1-σ ellipse of a 2 × 2 covariance block (the horizontal one in 3-D).
struct Ellipse {
  double major_m = 0.0;    ///< semi-major axis √λ_max [m]
  double minor_m = 0.0;    ///< semi-minor axis √λ_min [m]
  double angle_rad = 0.0;  ///< of the major axis from +x, in (−π/2, π/2]
};
Ellipse sigma_ellipse(const Eigen::Matrix2d& covariance);

/// One epoch's estimates.
struct EpochEstimate {
  int k = 0;
  double t_s = 0.0;
  Points estimate;                          ///< D × (N+1), relative frame (columns 0, 1 known)
  std::vector<Eigen::MatrixXd> covariance;  ///< per UAV 1..N, D × D (zero for known coordinates)
  /// The epoch's frame pose in the obstacle map (the log's, else the previous epoch's, else the
  /// launch frame: io/readings.h): the world of the estimates.
  RelativeFrame frame;
  bool unobservable = false;                ///< some UAV was not fixed by this epoch's links
  /// localize(): the CRLB at the estimate, √(tr κ / N_u) [m] (bounds/crlb.h), its links' LOS
  /// predicted from the estimate; −1 for track().
  double crlb_rmse_m = -1.0;
  /// localize(): the bound on the frame's heading at the estimate [rad] (heading_bound_rad,
  /// bounds/crlb.h; +∞ where unbounded); −1 for track().
  double heading_bound_rad = -1.0;
  /// How far the estimate's mirror image (2-D: across the frame's x-axis, y → −y; 3-D: across
  /// its xy-plane, z → −z; either fits range-only readings exactly as well) lies in the
  /// estimator's own covariance, max_n √(Δ_nᵀ P_n⁻¹ Δ_n) over the UAVs n with a positive
  /// definite block (Δ_n = −2 × the last coordinate of n along that axis): a lower bound of the
  /// whole estimate's Mahalanobis distance to its mirror. NaN without covariances.
  double mirror_margin = std::numeric_limits<double>::quiet_NaN();
  /// The mirror image lies within kMirrorSigma of the estimate (mirror_margin below it): the
  /// estimator cannot tell the two apart, and which one it gives is its convention's or its
  /// prior's (docs/model.md, "Reflection ambiguity").
  bool ambiguous = false;
};

/// The margin below which an estimate counts as ambiguous (EpochEstimate::ambiguous) [σ].
inline constexpr double kMirrorSigma = 3.0;

/// EpochEstimate::mirror_margin of a D × (N+1) estimate and its UAVs' covariance blocks.
double mirror_margin(const Points& estimate, const std::vector<Eigen::MatrixXd>& covariance);

/// Whether some UAV's variance (the trace of its block) exceeds σ_max² (CrlbOptions, the
/// estimators' information floor): the unobservable rule of an update that holds a reading or a
/// few, which fix no UAV on their own (an asynchronous log's, a timed epoch's parts).
bool variance_beyond_floor(const std::vector<Eigen::MatrixXd>& covariance);

struct ReplaySummary {
  long long epochs = 0;
  long long unobservable_epochs = 0;
  /// The epochs (ticks, with a rate) whose estimate is ambiguous, by k.
  std::vector<int> ambiguous;
  /// ReplayOptions::rate_hz: the estimates written at the ticks, and those unobservable (a
  /// UAV's variance beyond σ_max²).
  long long estimates = 0;
  long long unobservable_estimates = 0;
  SkippedLines skipped_measurements;
  SkippedLines skipped_commands;
};

/// How track() treats an asynchronous log (version 3: each reading at its own time).
struct ReplayOptions {
  /// The motion model between epochs Δt apart: each UAV's position a random walk of
  /// N(0, q² Δt I) [q in m/√s] (1 m/√s: about 1 m over 1 s, a UAV cruising at 1 m/s).
  double process_noise_m_per_sqrt_s = 1.0;
  /// Estimates at this rate [Hz], at the ticks t₀ + m / rate from the first epoch's time: each
  /// the newest epoch's at or before the tick, its variance grown by q² over the time since;
  /// 0: one per epoch. Only for an asynchronous log.
  double rate_hz = 0.0;
};

/// The estimator's view of `epoch` (it refers to `epoch`: keep it alive and unchanged).
EstimatorInput estimator_input(const Epoch& epoch);

/// The EKF over `log`'s epochs (see the header); `commands` may be null. Calls `on_epoch` per
/// epoch (per tick with `options.rate_hz`). An asynchronous log's epochs are its time stamps (or
/// windows, LogReaderOptions::window_s) in time order, each UAV moving as the random walk of
/// `options` between them plus, with a command log, the part of each command's step that the
/// time since the previous epoch covers (a row's step spread evenly until the next row's t_s;
/// the last row's interval the one before it, a lone row's control.dt). Throws InputError
/// from the readers, std::runtime_error if an estimate is not finite.
ReplaySummary track(const Scenario& scenario, MeasurementLogReader& log, CommandLogReader* commands,
                    const std::function<void(const EpochEstimate&)>& on_epoch, const ReplayOptions& options = {});

/// The ML estimator (estimation/ml.h, its covariance κ = J(θ̂)⁻¹ on) over `log`'s epochs, fed
/// as track() feeds the EKF; on a LoopLogWriter log it gives the in-loop `ml` estimates bit for
/// bit. Each epoch also carries the CRLB at its estimate. An asynchronous log must be read in
/// windows (LogReaderOptions::window_s).
ReplaySummary localize(const Scenario& scenario, MeasurementLogReader& log, CommandLogReader* commands,
                       const std::function<void(const EpochEstimate&)>& on_epoch);

}  // namespace skein
