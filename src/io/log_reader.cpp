// The streaming readers of io/measurement_log.h: one epoch at a time through a fixed line
// buffer (src/io/line_reader.h), every line checked, errors naming FILE:LINE, the column and
// what was expected.
#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <system_error>
#include <unordered_map>

#include "io/line_reader.h"
#include "skein/core/error.h"
#include "skein/io/measurement_log.h"

namespace skein {

namespace internal {

LineReader::LineReader(std::istream& in, std::size_t max_line, std::size_t chunk)
    : in_(in), max_line_(max_line), buffer_(chunk + max_line + 1) {}

bool LineReader::fill() {
  if (eof_) return false;
  if (begin_ > 0) {
    std::memmove(buffer_.data(), buffer_.data() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  in_.read(buffer_.data() + end_, static_cast<std::streamsize>(buffer_.size() - end_));
  const auto got = static_cast<std::size_t>(in_.gcount());
  end_ += got;
  if (got == 0 || !in_) eof_ = true;
  return got > 0;
}

bool LineReader::next(std::string_view& line) {
  too_long_ = false;
  // The rest of a line cut at max_line_ on the previous call.
  while (skipping_) {
    const void* nl = std::memchr(buffer_.data() + begin_, '\n', end_ - begin_);
    if (nl) {
      begin_ = static_cast<std::size_t>(static_cast<const char*>(nl) - buffer_.data()) + 1;
      skipping_ = false;
    } else {
      begin_ = end_;
      if (!fill()) {
        skipping_ = false;
        if (end_ == begin_) return false;
      }
    }
  }
  for (;;) {
    const char* start = buffer_.data() + begin_;
    const std::size_t unread = end_ - begin_;
    const void* nl = std::memchr(start, '\n', unread);
    std::size_t length = nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - start) : unread;
    if (nl || eof_ || unread > max_line_) {
      if (!nl && eof_ && unread == 0) return false;
      ++number_;
      if (length > max_line_) {
        too_long_ = true;
        length = max_line_;
        if (nl) begin_ += static_cast<std::size_t>(static_cast<const char*>(nl) - start) + 1;
        else {
          begin_ += length;
          skipping_ = true;
        }
      } else {
        begin_ += length + (nl ? 1 : 0);
      }
      if (length > 0 && start[length - 1] == '\r') --length;
      line = std::string_view(start, length);
      return true;
    }
    fill();
  }
}

}  // namespace internal

namespace {

using internal::LineReader;

constexpr std::size_t kMeasurementFields = 8;  ///< version 2's; version 1 has no sigma, version 3 no k
constexpr std::size_t kCommandFields = 6;

/// A line's fields split at commas (at most `max` + 1 are kept: more is an error anyway).
std::size_t split(std::string_view line, std::string_view* fields, std::size_t max) {
  std::size_t n = 0;
  for (;;) {
    const std::size_t comma = line.find(',');
    if (n < max + 1) fields[n] = line.substr(0, comma);
    ++n;
    if (comma == std::string_view::npos) return n;
    line.remove_prefix(comma + 1);
  }
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool parse_int(std::string_view s, long long& out) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size() && !s.empty();
}

bool parse_double(std::string_view s, double& out) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size() && !s.empty();
}

/// Text of a field for a message, cut to a readable length.
std::string shown(std::string_view s) {
  constexpr std::size_t kShown = 40;
  return s.size() <= kShown ? fmt::format("`{}`", s) : fmt::format("`{}…`", s.substr(0, kShown));
}

/// What went wrong with one line: its column (empty for the line as a whole) and message.
struct LineProblem {
  std::string key, message;
};

/// One version of a log: its first line and its header.
struct LogVersion {
  std::size_t number;
  const char* version_line;
  const char* header;
};
constexpr LogVersion kMeasurementVersions[] = {{1, kMeasurementLogVersion1Line, kMeasurementLogVersion1Header},
                                               {3, kMeasurementLogVersion3Line, kMeasurementLogVersion3Header},
                                               {2, kMeasurementLogVersionLine, kMeasurementLogHeader}};
constexpr LogVersion kCommandVersions[] = {{1, kCommandLogVersionLine, kCommandLogHeader}};

/// Checks the version line (one of `versions`, the last the one a file should start with) and
/// its header (comments and blank lines before the header allowed); the version read. Throws
/// InputError: a file that is not such a log is refused even with skip_bad.
template <std::size_t V>
std::size_t read_preamble(LineReader& lines, const std::string& source, const LogVersion (&versions)[V],
                          const char* what) {
  std::string_view line;
  const auto where = [&] { return fmt::format("{}:{}", source, lines.number()); };
  const char* newest = versions[V - 1].version_line;
  if (!lines.next(line))
    throw InputError(source, "", fmt::format("empty file; expected a {} log starting with `{}`", what, newest));
  std::size_t v = 0;
  while (v < V && line != versions[v].version_line) ++v;
  if (v == V) {
    const std::string prefix = std::string(newest, std::strlen(newest) - 1);  // "# skein measurements "
    if (line.substr(0, prefix.size()) == prefix)
      throw InputError(where(), "",
                       fmt::format("unsupported version {} of the {} log; this skein reads versions 1 to {} (`{}`)",
                                   shown(line.substr(prefix.size())), what, V, newest));
    throw InputError(where(), "", fmt::format("expected the version line `{}`, got {}", newest, shown(line)));
  }
  const char* header = versions[v].header;
  while (lines.next(line)) {
    if (line.empty() || line.front() == '#') continue;
    if (trim(line) == header) return versions[v].number;
    throw InputError(where(), "", fmt::format("expected the header `{}`, got {}", header, shown(line)));
  }
  throw InputError(source, "", fmt::format("the file ends before the header `{}`", header));
}

std::unique_ptr<std::istream> open_file(const std::filesystem::path& file) {
  auto in = std::make_unique<std::ifstream>(file, std::ios::binary);
  if (!*in) throw InputError(file.string(), "", fmt::format("cannot open the file: {}", std::strerror(errno)));
  return in;
}

/// Counts and keeps the reasons of skipped lines.
void note_skipped(SkippedLines& skipped, std::size_t keep, std::string reason) {
  ++skipped.count;
  if (skipped.reasons.size() < keep) skipped.reasons.push_back(std::move(reason));
}

std::string located(const std::string& source, long long line, const std::string& key, const std::string& message) {
  return key.empty() ? fmt::format("{}:{}: {}", source, line, message)
                     : fmt::format("{}:{}: {}: {}", source, line, key, message);
}

}  // namespace

// ---- MeasurementLogReader ------------------------------------------------------------------

/// One well-formed data line of a measurement log.
struct LogLine {
  int k = 0;  ///< epoch logs only
  double t = 0.0;
  Reading r;
  long long number = 0;
};

/// The readings of one window of an asynchronous log with each pair's range readings merged:
/// their inverse-variance weighted mean with σ = (Σ σᵢ⁻²)^(−1/2) where each gives a σ, else
/// their mean (rss_dbm in dB, baseline_m) without one; of a pose or velocity row the newest. Angles pass
/// as they stand (a repeated one is refused as a duplicate).
class WindowMerge {
 public:
  void clear() {
    merged_.clear();
    index_.clear();
  }
  /// Adds `l`; a problem when its LOS verdict conflicts with an earlier reading of its pair.
  std::optional<LineProblem> add(const LogLine& l, int nodes) {
    const Reading& r = l.r;
    const bool valid = r.i >= 0 && r.i <= nodes && r.j >= 0 && r.j <= nodes;
    const bool averaged = r.kind == ReadingKind::range_m || r.kind == ReadingKind::rss_dbm || r.kind == ReadingKind::baseline_m;
    const bool pose = is_pose_kind(r.kind) || is_velocity_kind(r.kind);  // the newest kept
    if (!valid || (!averaged && !pose)) {
      merged_.push_back({l, 0.0, 0.0, 0.0, 0, false});
      return std::nullopt;
    }
    const long long a = std::min(r.i, r.j), b = std::max(r.i, r.j);
    const long long key = (a * (nodes + 1) + b) * kKinds + static_cast<long long>(r.kind);
    const auto [it, fresh] = index_.try_emplace(key, merged_.size());
    if (fresh) merged_.push_back({l, 0.0, 0.0, 0.0, 0, true});
    Entry& e = merged_[it->second];
    if (pose) {
      e.line = l;  // the newest pose (velocity) of the window
      return std::nullopt;
    }
    if (!fresh && e.line.r.los != r.los)
      return LineProblem{"los", fmt::format("conflicting LOS flags: the pair ({}, {}) is reported otherwise by line {} "
                                            "of the same window",
                                            a, b, e.line.number)};
    if (!fresh && e.line.r.sigma.has_value() != r.sigma.has_value()) e.weighted = false;
    const double w = r.sigma ? 1.0 / (*r.sigma * *r.sigma) : 1.0;
    e.sum_wz += w * r.value;
    e.sum_w += w;
    e.sum_z += r.value;
    ++e.count;
    return std::nullopt;
  }
  /// The merged readings, in the order of their first line, each with that line's number.
  template <class F>
  void each(F&& f) {
    for (Entry& e : merged_) {
      if (e.count > 1) {
        const bool weighted = e.weighted && e.line.r.sigma.has_value();
        e.line.r.value = weighted ? e.sum_wz / e.sum_w : e.sum_z / e.count;
        e.line.r.sigma = weighted ? std::optional<double>(1.0 / std::sqrt(e.sum_w)) : std::nullopt;
      }
      f(e.line);
    }
  }

 private:
  static constexpr long long kKinds = static_cast<long long>(ReadingKind::axis_y_z) + 1;
  struct Entry {
    LogLine line;
    double sum_wz, sum_w, sum_z;
    int count;
    bool weighted;  ///< every reading so far gives a σ
  };
  std::vector<Entry> merged_;
  std::unordered_map<long long, std::size_t> index_;
};

struct MeasurementLogReader::State {
  std::unique_ptr<std::istream> owned;
  std::string source;
  LogReaderOptions options;
  std::unique_ptr<LineReader> lines;
  EpochAssembler assembler;
  SkippedLines skipped;
  std::optional<LogLine> pending;  ///< the first line of the next epoch, read ahead
  std::vector<long long> epoch_lines;  ///< line of each reading given to the assembler this epoch
  std::size_t version = 2;
  std::vector<ReadingProblem> incomplete;
  std::vector<std::size_t> dropped;
  long long epochs = 0;
  // Asynchronous logs (version 3).
  int next_k = 0;                ///< the epoch number of the next time-stamp run
  std::optional<double> last_t;  ///< the last accepted line's time
  std::optional<double> first_t; ///< the first accepted line's time (windows count from it)
  WindowMerge merge;

  State(std::istream& in, std::string name, ReadingsModel model, LogReaderOptions o)
      : source(std::move(name)), options(o),
        lines(std::make_unique<LineReader>(in, o.max_line_bytes)), assembler(std::move(model)) {}

  bool timed() const { return version == 3; }
  std::size_t fields() const { return version == 2 ? kMeasurementFields : 7; }
  const char* header() const {
    return version == 1 ? kMeasurementLogVersion1Header : version == 2 ? kMeasurementLogHeader : kMeasurementLogVersion3Header;
  }

  /// A bad line: refused (InputError) or, with skip_bad, counted.
  void bad(long long line, const std::string& key, const std::string& message) {
    if (!options.skip_bad) throw InputError(fmt::format("{}:{}", source, line), key, message);
    note_skipped(skipped, options.kept_reasons, located(source, line, key, message));
  }

  /// Parses one data line into `l`; a problem when it is malformed.
  std::optional<LineProblem> parse(std::string_view line, LogLine& l) const {
    std::string_view f[kMeasurementFields + 1];
    const std::size_t n = split(line, f, kMeasurementFields);
    const std::size_t c = timed() ? 0 : 1;  // the columns after k
    if (n < 5 + c || n > fields())
      return LineProblem{"", fmt::format("expected {} comma-separated fields ({}), got {}", fields(), header(), n)};
    long long kk = 0, i = 0, j = 0;
    if (!timed() && (!parse_int(f[0], kk) || kk < 0 || kk > INT_MAX))
      return LineProblem{"k", fmt::format("expected an epoch number, an integer in 0..{}, got {}", INT_MAX, shown(f[0]))};
    if (!parse_double(f[c], l.t)) return LineProblem{"t_s", fmt::format("expected a time in s, got {}", shown(f[c]))};
    const int nodes = assembler.model().uav_count;
    if (!parse_int(f[c + 1], i) || i < INT_MIN || i > INT_MAX)
      return LineProblem{"i", fmt::format("expected a node id 0..{}, got {}", nodes, shown(f[c + 1]))};
    if (!parse_int(f[c + 2], j) || j < INT_MIN || j > INT_MAX)
      return LineProblem{"j", fmt::format("expected a node id 0..{}, got {}", nodes, shown(f[c + 2]))};
    const std::optional<ReadingKind> kind = parse_reading_kind(trim(f[c + 3]));
    if (!kind)
      return LineProblem{"kind", fmt::format("unknown kind {}; expected one of {}", shown(f[c + 3]), reading_kind_names())};
    Reading& r = l.r;
    if (!parse_double(f[c + 4], r.value))
      return LineProblem{"value", fmt::format("expected a number, got {}", shown(f[c + 4]))};
    const std::string_view los = n > c + 5 ? trim(f[c + 5]) : std::string_view();
    if (los.empty()) r.los.reset();
    else if (los == "1" || los == "los") r.los = true;
    else if (los == "0" || los == "nlos") r.los = false;
    else return LineProblem{"los", fmt::format("expected an empty field, 1 or los, 0 or nlos, got {}", shown(los))};
    const std::string_view sigma = n > c + 6 ? trim(f[c + 6]) : std::string_view();
    r.sigma.reset();
    if (!sigma.empty()) {
      double value = 0.0;
      if (!parse_double(sigma, value))
        return LineProblem{"sigma", fmt::format("expected an empty field or a standard deviation in m, got {}", shown(sigma))};
      r.sigma = value;
    }
    l.k = static_cast<int>(kk);
    r.i = static_cast<int>(i);
    r.j = static_cast<int>(j);
    r.kind = *kind;
    return std::nullopt;
  }

  /// The next well-formed data line; false at the end.
  bool next_line(LogLine& l) {
    std::string_view line;
    while (lines->next(line)) {
      l.number = lines->number();
      if (lines->too_long()) {
        bad(l.number, "", fmt::format("line longer than {} bytes", options.max_line_bytes));
        continue;
      }
      if (trim(line).empty() || line.front() == '#') continue;
      if (auto p = parse(line, l)) {
        bad(l.number, p->key, p->message);
        continue;
      }
      return true;
    }
    if (lines->failed()) throw InputError(source, "", "read error");
    return false;
  }

  /// The read-ahead line, else the next one; an asynchronous log's lines in time order.
  bool take(LogLine& l) {
    if (pending) {
      l = *pending;
      pending.reset();
      return true;
    }
    while (next_line(l)) {
      if (timed() && std::isfinite(l.t) && last_t && l.t < *last_t) {
        bad(l.number, "t_s",
            fmt::format("time going backwards: t_s = {} after {}; expected the readings in time order (t_s "
                        "non-decreasing)",
                        l.t, *last_t));
        continue;
      }
      return true;
    }
    return false;
  }

  /// Begins an epoch at `l`; false (the line counted bad) when the assembler refuses it.
  bool begin(const LogLine& l, int k, double t) {
    if (auto p = assembler.begin(k, t)) {
      bad(l.number, p->key, p->message);
      return false;
    }
    if (timed()) {
      last_t = l.t;
      if (!first_t) first_t = l.t;
    }
    epoch_lines.clear();
    return true;
  }

  void add(const LogLine& l) {
    epoch_lines.push_back(l.number);  // index i of the assembler's readings: line epoch_lines[i]
    if (auto p = assembler.add(l.r)) bad(l.number, p->key, p->message);
  }

  /// Finishes the assembler's epoch into `out`, its incomplete pairs refused or skipped.
  void complete(Epoch& out) {
    assembler.finish(out, &incomplete, &dropped);
    if (incomplete.empty()) return;
    const ReadingProblem& p = incomplete.front();
    if (!options.skip_bad) bad(epoch_lines[p.index], p.key, p.message);
    // Every reading of a left-out pair is a skipped line; the reason is kept once per pair.
    for (const ReadingProblem& q : incomplete)
      if (skipped.reasons.size() < options.kept_reasons)
        skipped.reasons.push_back(located(source, epoch_lines[q.index], q.key, q.message));
    skipped.count += static_cast<long long>(dropped.size());
  }

  /// An epoch log's next epoch: the lines of one k, sharing its t_s.
  bool next_epoch(Epoch& out) {
    LogLine l;
    do {
      if (!take(l)) return false;
    } while (!begin(l, l.k, l.t));
    const int k = l.k;
    const double t = l.t;
    add(l);
    while (take(l)) {
      if (l.k != k) {
        pending = l;
        break;
      }
      if (l.t != t) {
        bad(l.number, "t_s",
            fmt::format("expected t_s = {} on every line of epoch k = {} (its first line's), got {}", t, k, l.t));
        continue;
      }
      add(l);
    }
    complete(out);
    return true;
  }

  /// An asynchronous log's next run: the readings of one time stamp up to the first that the
  /// run already holds (the other direction of a pair, a repeated reading), which starts the
  /// next run at the same time.
  bool next_run(Epoch& out) {
    LogLine l;
    do {
      if (!take(l)) return false;
    } while (!begin(l, next_k, l.t));
    ++next_k;
    const double t = l.t;
    add(l);
    while (take(l)) {
      if (l.t != t || assembler.holds(l.r)) {
        pending = l;
        break;
      }
      add(l);
    }
    complete(out);
    return true;
  }

  /// An asynchronous log's next window of `window_s` seconds from the first reading (epoch k
  /// holds t − t₀ in [k w, (k + 1) w) and is stamped t₀ + k w), its pairs' ranges merged.
  bool next_window(Epoch& out, double w) {
    const auto window_of = [&](double t) { return std::floor((t - *first_t) / w); };
    LogLine l;
    double k = 0.0;
    for (;;) {
      if (!take(l)) return false;
      if (!std::isfinite(l.t)) {
        bad(l.number, "t_s", fmt::format("expected a finite time in s, got {}", l.t));
        continue;
      }
      if (!first_t) first_t = l.t;
      k = window_of(l.t);
      if (k > INT_MAX) {
        bad(l.number, "t_s", fmt::format("t_s = {} is beyond epoch {} of {} s windows", l.t, INT_MAX, w));
        continue;
      }
      if (begin(l, static_cast<int>(k), *first_t + k * w)) break;
    }
    next_k = static_cast<int>(k) + 1;
    merge.clear();
    const int nodes = assembler.model().uav_count;
    do {
      if (window_of(l.t) != k) {
        pending = l;
        break;
      }
      last_t = l.t;
      if (auto p = merge.add(l, nodes)) bad(l.number, p->key, p->message);
    } while (take(l));
    merge.each([&](const LogLine& m) { add(m); });
    complete(out);
    return true;
  }
};

MeasurementLogReader::MeasurementLogReader(std::istream& in, std::string source, ReadingsModel model,
                                           LogReaderOptions options)
    : state_(std::make_unique<State>(in, std::move(source), std::move(model), options)) {
  start();
}

MeasurementLogReader::MeasurementLogReader(const std::filesystem::path& file, ReadingsModel model,
                                           LogReaderOptions options) {
  auto in = open_file(file);
  state_ = std::make_unique<State>(*in, file.string(), std::move(model), options);
  state_->owned = std::move(in);
  start();
}

void MeasurementLogReader::start() {
  State& s = *state_;
  s.version = read_preamble(*s.lines, s.source, kMeasurementVersions, "measurement");
  const double w = s.options.window_s;
  for (const double v : {w, s.options.first_window_s})
    if (!(v >= 0.0 && std::isfinite(v)))
      throw std::invalid_argument(fmt::format("measurement log reader: a window must be finite and ≥ 0 s, got {}", v));
  if (w > 0.0 && !s.timed())
    throw InputError(s.source, "",
                     fmt::format("a window of {} s bins an asynchronous log (version 3: `{}`); this is a log of "
                                 "epochs (version {}), read as it stands",
                                 w, kMeasurementLogVersion3Line, s.version));
}

MeasurementLogReader::~MeasurementLogReader() = default;
MeasurementLogReader::MeasurementLogReader(MeasurementLogReader&&) noexcept = default;
MeasurementLogReader& MeasurementLogReader::operator=(MeasurementLogReader&&) noexcept = default;

const SkippedLines& MeasurementLogReader::skipped() const { return state_->skipped; }
const std::string& MeasurementLogReader::source() const { return state_->source; }
long long MeasurementLogReader::lines() const { return state_->lines->number(); }
long long MeasurementLogReader::epochs() const { return state_->epochs; }
bool MeasurementLogReader::asynchronous() const { return state_->timed(); }
bool MeasurementLogReader::windowed() const { return state_->timed() && state_->options.window_s > 0.0; }

bool MeasurementLogReader::next(Epoch& out) {
  State& s = *state_;
  if (!s.timed()) {
    if (!s.next_epoch(out)) return false;
    ++s.epochs;
    return true;
  }
  // An asynchronous log's runs or windows without a link (pose rows, a baseline) only carry
  // their pose and baseline to the next.
  const auto next_epoch = [&] {
    if (s.options.window_s > 0.0) return s.next_window(out, s.options.window_s);
    if (s.epochs == 0 && s.options.first_window_s > 0.0) return s.next_window(out, s.options.first_window_s);
    return s.next_run(out);
  };
  while (next_epoch())
    if (!out.z.links.empty()) {
      ++s.epochs;
      return true;
    }
  return false;
}

// ---- CommandLogReader ----------------------------------------------------------------------

struct CommandLogReader::State {
  std::unique_ptr<std::istream> owned;
  std::string source;
  int dimension = 2;
  int uav_count = 0;
  LogReaderOptions options;
  std::unique_ptr<LineReader> lines;
  SkippedLines skipped;
  bool any_epoch = false;
  int last_k = 0;
  double last_t = 0.0;
  bool pending = false;
  int pending_k = 0;
  double pending_t = 0.0;
  int pending_uav = 0;
  Eigen::Vector3d pending_step;
  long long pending_line = 0;
  std::vector<char> seen;  ///< per uav (0..N): a row in this epoch

  State(std::istream& in, std::string name, int d, int n, LogReaderOptions o)
      : source(std::move(name)), dimension(d), uav_count(n), options(o),
        lines(std::make_unique<LineReader>(in, o.max_line_bytes)), seen(static_cast<std::size_t>(n) + 1, 0) {}

  void bad(long long line, const std::string& key, const std::string& message) {
    if (!options.skip_bad) throw InputError(fmt::format("{}:{}", source, line), key, message);
    note_skipped(skipped, options.kept_reasons, located(source, line, key, message));
  }

  std::optional<LineProblem> parse(std::string_view line, int& k, double& t, int& uav, Eigen::Vector3d& step) const {
    std::string_view f[kCommandFields + 1];
    const std::size_t n = split(line, f, kCommandFields);
    if (n != kCommandFields && !(dimension == 2 && n == kCommandFields - 1))
      return LineProblem{"", fmt::format("expected {} comma-separated fields ({}), got {}", kCommandFields,
                                         kCommandLogHeader, n)};
    long long kk = 0, u = 0;
    if (!parse_int(f[0], kk) || kk < 0 || kk > INT_MAX)
      return LineProblem{"k", fmt::format("expected an epoch number, an integer in 0..{}, got {}", INT_MAX, shown(f[0]))};
    if (!parse_double(f[1], t) || !std::isfinite(t))
      return LineProblem{"t_s", fmt::format("expected a finite time in s, got {}", shown(f[1]))};
    if (!parse_int(f[2], u) || u < 0 || u > uav_count)
      return LineProblem{"uav", fmt::format("expected 0 (the user's own step) or a UAV id 1..{}, got {}", uav_count,
                                            shown(f[2]))};
    static constexpr const char* kKeys[3] = {"dx_m", "dy_m", "dz_m"};
    step.setZero();
    for (int c = 0; c < 3; ++c) {
      const std::string_view v = static_cast<std::size_t>(3 + c) < n ? trim(f[3 + c]) : std::string_view();
      if (c == 2 && dimension == 2) {
        if (!v.empty()) return LineProblem{"dz_m", fmt::format("expected an empty dz_m in 2-D, got {}", shown(v))};
        continue;
      }
      double x = 0.0;
      if (!parse_double(v, x) || !std::isfinite(x))
        return LineProblem{kKeys[c], fmt::format("expected a finite step in m, got {}", shown(v))};
      step[c] = x;
    }
    k = static_cast<int>(kk);
    uav = static_cast<int>(u);
    return std::nullopt;
  }

  bool next_line(int& k, double& t, int& uav, Eigen::Vector3d& step, long long& line_number) {
    std::string_view line;
    while (lines->next(line)) {
      line_number = lines->number();
      if (lines->too_long()) {
        bad(line_number, "", fmt::format("line longer than {} bytes", options.max_line_bytes));
        continue;
      }
      if (trim(line).empty() || line.front() == '#') continue;
      if (auto p = parse(line, k, t, uav, step)) {
        bad(line_number, p->key, p->message);
        continue;
      }
      return true;
    }
    if (lines->failed()) throw InputError(source, "", "read error");
    return false;
  }
};

CommandLogReader::CommandLogReader(std::istream& in, std::string source, int dimension, int uav_count,
                                   LogReaderOptions options)
    : state_(std::make_unique<State>(in, std::move(source), dimension, uav_count, options)) {
  read_preamble(*state_->lines, state_->source, kCommandVersions, "command");
}

CommandLogReader::CommandLogReader(const std::filesystem::path& file, int dimension, int uav_count,
                                   LogReaderOptions options) {
  auto in = open_file(file);
  state_ = std::make_unique<State>(*in, file.string(), dimension, uav_count, options);
  state_->owned = std::move(in);
  read_preamble(*state_->lines, state_->source, kCommandVersions, "command");
}

CommandLogReader::~CommandLogReader() = default;
CommandLogReader::CommandLogReader(CommandLogReader&&) noexcept = default;
CommandLogReader& CommandLogReader::operator=(CommandLogReader&&) noexcept = default;

const SkippedLines& CommandLogReader::skipped() const { return state_->skipped; }
long long CommandLogReader::lines() const { return state_->lines->number(); }

bool CommandLogReader::next(CommandEpoch& out) {
  State& s = *state_;
  int k = 0, uav = 0;
  double t = 0.0;
  Eigen::Vector3d step;
  long long line = 0;
  for (;;) {
    if (s.pending) {
      k = s.pending_k;
      t = s.pending_t;
      uav = s.pending_uav;
      step = s.pending_step;
      line = s.pending_line;
      s.pending = false;
    } else if (!s.next_line(k, t, uav, step, line)) {
      return false;
    }
    if (s.any_epoch && k <= s.last_k) {
      s.bad(line, "k",
            fmt::format("epoch going backwards: k = {} after epoch k = {}; expected each epoch's lines together and "
                        "k increasing",
                        k, s.last_k));
      continue;
    }
    if (s.any_epoch && t < s.last_t) {
      s.bad(line, "t_s", fmt::format("time going backwards: t_s = {} after {}; expected t_s non-decreasing", t, s.last_t));
      continue;
    }
    break;
  }
  s.any_epoch = true;
  s.last_k = k;
  s.last_t = t;
  out.k = k;
  out.t_s = t;
  out.steps.setZero(s.dimension, s.uav_count);
  out.user_step.reset();
  std::fill(s.seen.begin(), s.seen.end(), 0);
  const int epoch_k = k;
  for (;;) {
    if (t != out.t_s) {
      s.bad(line, "t_s", fmt::format("expected t_s = {} on every line of epoch k = {}, got {}", out.t_s, k, t));
    } else if (s.seen[static_cast<std::size_t>(uav)]) {
      s.bad(line, "uav", fmt::format("duplicate row: uav {} already has a step in epoch k = {}", uav, k));
    } else {
      s.seen[static_cast<std::size_t>(uav)] = 1;
      // Coefficient by coefficient: GCC 12 misreads the vectorized copy of a head of a
      // 3-vector into a dynamic vector as an over-read (-Wstringop-overread).
      Vec v(s.dimension);
      for (int c = 0; c < s.dimension; ++c) v[c] = step[c];
      if (uav == 0) out.user_step = std::move(v);
      else out.steps.col(uav - 1) = v;
    }
    if (!s.next_line(k, t, uav, step, line)) break;
    if (k != epoch_k) {
      s.pending = true;
      s.pending_k = k;
      s.pending_t = t;
      s.pending_uav = uav;
      s.pending_step = step;
      s.pending_line = line;
      break;
    }
  }
  return true;
}

}  // namespace skein
