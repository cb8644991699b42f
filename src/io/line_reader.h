#pragma once
// Lines of a text stream through one fixed buffer: memory bounded by the longest allowed line,
// whatever the stream's length (the log readers of io/measurement_log.h).
#include <cstddef>
#include <istream>
#include <string_view>
#include <vector>

namespace skein::internal {

class LineReader {
 public:
  /// Lines longer than `max_line` bytes are reported (too_long) and skipped whole.
  explicit LineReader(std::istream& in, std::size_t max_line = 4096, std::size_t chunk = 1 << 16);

  /// The next line without its '\n' (and a trailing '\r'); false at the end of the stream.
  /// The view stays valid until the next call.
  bool next(std::string_view& line);
  /// The 1-based number of the line last returned.
  long long number() const { return number_; }
  /// Whether the line last returned was cut at max_line bytes (the rest was skipped).
  bool too_long() const { return too_long_; }
  /// Whether the stream failed other than at its end.
  bool failed() const { return in_.bad(); }

 private:
  bool fill();

  std::istream& in_;
  std::size_t max_line_;
  std::vector<char> buffer_;
  std::size_t begin_ = 0, end_ = 0;  ///< the unread bytes [begin_, end_)
  long long number_ = 0;
  bool too_long_ = false;
  bool eof_ = false;
  bool skipping_ = false;  ///< inside the rest of a line cut at max_line_
};

}  // namespace skein::internal
