#include "skein/io/measurement_log.h"

#include <fmt/format.h>

#include <iterator>
#include <ostream>
#include <stdexcept>

namespace skein {
namespace {

void put(std::ostream& out, const std::string& text, const char* what) {
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  if (!out) throw std::runtime_error(fmt::format("cannot write the {} log", what));
}

void flush(std::ostream& out, const char* what) {
  out.flush();
  if (!out) throw std::runtime_error(fmt::format("cannot write the {} log", what));
}

const char* los_field(const std::optional<bool>& los) { return !los ? "" : *los ? "1" : "0"; }

}  // namespace

MeasurementLogWriter::MeasurementLogWriter(std::ostream& out, LogWriterOptions options)
    : out_(out), options_(options) {
  if (options.asynchronous)
    put(out_, fmt::format("{}\n{}\n", kMeasurementLogVersion3Line, kMeasurementLogVersion3Header), "measurement");
  else
    put(out_, fmt::format("{}\n{}\n", kMeasurementLogVersionLine, kMeasurementLogHeader), "measurement");
}

void MeasurementLogWriter::write(int k, double t_s, const Received& z, double baseline_m, const RelativeFrame& frame) {
  epoch_readings(z, baseline_m, frame, readings_);
  write(k, t_s, readings_);
}

void MeasurementLogWriter::write(int k, double t_s, const std::vector<Reading>& readings) {
  buffer_.clear();
  auto it = std::back_inserter(buffer_);
  for (const Reading& r : readings) {
    if (!options_.asynchronous) fmt::format_to(it, "{},", k);
    fmt::format_to(it, "{},{},{},{},{},{},", t_s, r.i, r.j, to_string(r.kind), r.value, los_field(r.los));
    if (r.sigma) fmt::format_to(it, "{}", *r.sigma);
    buffer_ += '\n';
  }
  put(out_, buffer_, "measurement");
  if (options_.flush_each_epoch) flush();
}

void MeasurementLogWriter::flush() { skein::flush(out_, "measurement"); }

CommandLogWriter::CommandLogWriter(std::ostream& out, LogWriterOptions options) : out_(out), options_(options) {
  put(out_, fmt::format("{}\n{}\n", kCommandLogVersionLine, kCommandLogHeader), "command");
}

void CommandLogWriter::write(int k, double t_s, const Points& commands, const Vec* user_step) {
  buffer_.clear();
  auto it = std::back_inserter(buffer_);
  auto row = [&](int uav, const auto& step) {
    fmt::format_to(it, "{},{},{},{},{},", k, t_s, uav, step[0], step[1]);
    if (step.size() > 2) fmt::format_to(it, "{}", step[2]);
    buffer_ += '\n';
  };
  if (user_step) row(0, *user_step);
  for (Eigen::Index c = 0; c < commands.cols(); ++c) row(static_cast<int>(c) + 1, commands.col(c));
  put(out_, buffer_, "command");
  if (options_.flush_each_epoch) flush();
}

void CommandLogWriter::flush() { skein::flush(out_, "command"); }

}  // namespace skein
