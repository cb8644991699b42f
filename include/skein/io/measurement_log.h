#pragma once
// Measurement and command logs: CSV, versioned, one reading (or one command) per line
// (docs/logs.md).
//
//   # skein measurements 1
//   k,t_s,i,j,kind,value,los
//   0,0,2,1,range_m,4.021283716,
//
//   # skein commands 1
//   k,t_s,uav,dx_m,dy_m,dz_m
//   0,0,1,0.1,0,
//
// The writers write every reading of link (a, b), a < b, as the row (i, j) = (b, a) in metres
// and radians, then the epoch's baseline and pose rows (io/readings.h), numbers in their
// shortest round-trip form, so that reading a log back gives the same doubles bit for bit.
// A command row (k, uav) is the step sent to UAV `uav` after epoch k's estimate, in epoch k's
// relative frame [m]; uav = 0 the walking user's own step from k to k + 1; dz_m empty in 2-D.
//
// An asynchronous log (version 3) has no k column: each line is one reading at its own time,
//   # skein measurements 3
//   t_s,i,j,kind,value,los,sigma
//   0.0213,2,1,range_m,4.0213,,0.1
// and the reader makes its epochs: each time stamp's readings (a reading the epoch already
// holds, such as the other direction of a pair, starts the next epoch at the same time), or
// windows of LogReaderOptions::window_s seconds with each pair's ranges merged.
//
// The readers stream: one epoch per next() call through a fixed line buffer, so memory is
// bounded by the largest epoch whatever the log's length. Every line is checked (fields,
// numbers, ids, the epoch's order and time, io/readings.h for the readings themselves); a bad
// line raises InputError "FILE:LINE: COLUMN: what was expected, got what" or, with skip_bad,
// is skipped and counted (the first few reasons kept). The version line and the header are
// always required.
#include <Eigen/Core>
#include <filesystem>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "skein/core/frame.h"
#include "skein/core/geometry.h"
#include "skein/io/readings.h"

namespace skein {

/// The first line of each log and the header that follows it, as the writers write them.
/// Version 2 of the measurement log adds the `sigma` column (a range's own σ [m]); the
/// readers read version 1 too.
inline constexpr const char* kMeasurementLogVersionLine = "# skein measurements 2";
inline constexpr const char* kMeasurementLogHeader = "k,t_s,i,j,kind,value,los,sigma";
inline constexpr const char* kMeasurementLogVersion1Line = "# skein measurements 1";
inline constexpr const char* kMeasurementLogVersion1Header = "k,t_s,i,j,kind,value,los";
/// Version 3, the asynchronous log: no epochs, each reading at its own time (t_s
/// non-decreasing down the file), as a two-way-ranging radio reports one exchange at a time.
inline constexpr const char* kMeasurementLogVersion3Line = "# skein measurements 3";
inline constexpr const char* kMeasurementLogVersion3Header = "t_s,i,j,kind,value,los,sigma";
inline constexpr const char* kCommandLogVersionLine = "# skein commands 1";
inline constexpr const char* kCommandLogHeader = "k,t_s,uav,dx_m,dy_m,dz_m";

struct LogWriterOptions {
  /// Flush the stream after each epoch, so that a process killed between epochs loses
  /// nothing already written (default off: the stream's own buffering).
  bool flush_each_epoch = false;
  /// The measurement log as version 3, asynchronous: rows without k, each at the t_s it is
  /// written with (written in time order).
  bool asynchronous = false;
};

/// Writes a measurement log to a stream the caller owns (the version line and the header at
/// construction). Stream failures throw std::runtime_error.
class MeasurementLogWriter {
 public:
  explicit MeasurementLogWriter(std::ostream& out, LogWriterOptions options = {});

  /// One epoch as an estimator received it: every link of `z`, the baseline d₁ and the frame's
  /// pose (D × D rotation, D-vector origin).
  void write(int k, double t_s, const Received& z, double baseline_m, const RelativeFrame& frame);
  /// One epoch's readings as they stand (rows (i, j) as given, values in their own units);
  /// asynchronous: k is not written.
  void write(int k, double t_s, const std::vector<Reading>& readings);
  void flush();

 private:
  std::ostream& out_;
  LogWriterOptions options_;
  std::string buffer_;
  std::vector<Reading> readings_;
};

/// Writes a command log to a stream the caller owns (the version line and the header at
/// construction). Stream failures throw std::runtime_error.
class CommandLogWriter {
 public:
  explicit CommandLogWriter(std::ostream& out, LogWriterOptions options = {});

  /// The D × N steps sent after epoch k (relative frame of epoch k), one row per UAV, and,
  /// for a walking user, its own step to k + 1 first (uav 0).
  void write(int k, double t_s, const Points& commands, const Vec* user_step = nullptr);
  void flush();

 private:
  std::ostream& out_;
  LogWriterOptions options_;
  std::string buffer_;
};

struct LogReaderOptions {
  bool skip_bad = false;            ///< skip and count bad lines instead of refusing the log
  std::size_t kept_reasons = 10;    ///< how many skipped lines' reasons SkippedLines keeps
  std::size_t max_line_bytes = 4096;  ///< a longer line is bad
  /// An asynchronous log (version 3) binned into epochs of this many seconds from its first
  /// reading, each pair's range readings in a window merged into one (their inverse-variance
  /// mean, docs/logs.md); 0: each time stamp's readings one epoch, a reading that the epoch
  /// already holds (the other direction of a pair) starting the next at the same time. > 0 on
  /// a log of epochs is refused.
  double window_s = 0.0;
  /// An asynchronous log read at each time stamp: its first epoch the window of this many
  /// seconds from the first reading instead (merged as above) — the snapshot that starts a
  /// tracker without a launch formation; 0: its first time stamp. Ignored on a log of epochs.
  double first_window_s = 0.0;
};

/// The lines a lenient reader left out.
struct SkippedLines {
  long long count = 0;               ///< every skipped line
  std::vector<std::string> reasons;  ///< the first kept_reasons, each "FILE:LINE: [COLUMN: ]message"
};

/// Reads a measurement log epoch by epoch (see the header).
///   MeasurementLogReader log("m.csv", ReadingsModel::from(scenario));
///   for (Epoch e; log.next(e);) …
class MeasurementLogReader {
 public:
  /// Reads `in` (the caller's; named `source` in errors). Checks the version line and header.
  MeasurementLogReader(std::istream& in, std::string source, ReadingsModel model, LogReaderOptions options = {});
  /// Opens `file` (InputError if it cannot).
  MeasurementLogReader(const std::filesystem::path& file, ReadingsModel model, LogReaderOptions options = {});
  ~MeasurementLogReader();
  MeasurementLogReader(MeasurementLogReader&&) noexcept;
  MeasurementLogReader& operator=(MeasurementLogReader&&) noexcept;

  /// The next epoch into `out` (its storage reused; commands and user_motion empty); false at
  /// the end of the log.
  bool next(Epoch& out);
  const SkippedLines& skipped() const;
  const std::string& source() const;  ///< the name errors give the log
  long long lines() const;   ///< lines read so far
  long long epochs() const;  ///< epochs returned so far
  /// Whether the log is asynchronous (version 3): its epochs are time stamps or windows
  /// (LogReaderOptions::window_s), numbered 0, 1, … by the reader.
  bool asynchronous() const;
  /// Whether an asynchronous log is read in windows (LogReaderOptions::window_s > 0).
  bool windowed() const;

 private:
  void start();
  struct State;
  std::unique_ptr<State> state_;
};

/// One epoch of a command log.
struct CommandEpoch {
  int k = 0;
  double t_s = 0.0;
  Points steps;                  ///< D × N steps sent after epoch k (zero for a UAV without a row)
  std::optional<Vec> user_step;  ///< the user's own step from k to k + 1 (uav 0), if given
};

/// Reads a command log epoch by epoch (see the header).
class CommandLogReader {
 public:
  CommandLogReader(std::istream& in, std::string source, int dimension, int uav_count, LogReaderOptions options = {});
  CommandLogReader(const std::filesystem::path& file, int dimension, int uav_count, LogReaderOptions options = {});
  ~CommandLogReader();
  CommandLogReader(CommandLogReader&&) noexcept;
  CommandLogReader& operator=(CommandLogReader&&) noexcept;

  /// The next epoch's commands; false at the end of the log.
  bool next(CommandEpoch& out);
  const SkippedLines& skipped() const;
  long long lines() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace skein
