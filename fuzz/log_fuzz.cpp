// libFuzzer entry point: the log readers (io/measurement_log.h) on arbitrary bytes. The first
// byte picks the reader and the mode (bit 0: skip_bad; bit 1: the command log; bits 2 and 3: an
// asynchronous log read in windows of 0.05 s, or its first epoch such a window), the rest is the
// log. Epochs or an InputError is the contract; every epoch read must hold finite values (the
// readers' promise: no NaN reaches an estimator). Any other exception escapes and libFuzzer
// reports it, as it reports a crash, a sanitizer error, a timeout or memory beyond its limit.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>

#include "skein/io/measurement_log.h"
#include "skein/io/scenario.h"

namespace {

const skein::Scenario& scenario() {
  static const skein::Scenario s = skein::load_scenario(SKEIN_SOURCE_DIR "/tests/data/logs/hybrid-4.yaml");
  return s;
}

void check(bool ok) {
  if (!ok) std::abort();
}

void read_measurements(std::istream& in, const skein::LogReaderOptions& o) {
  skein::MeasurementLogReader log(in, "fuzz.csv", skein::ReadingsModel::from(scenario()), o);
  for (skein::Epoch e; log.next(e);) {
    check(e.z.range.allFinite() && e.z.bearing.allFinite());
    check(e.z.range.size() == static_cast<Eigen::Index>(e.z.links.size()));
    check(e.baseline_m > 0.0 && e.known.allFinite());
    check(e.frame.origin.allFinite() && e.frame.rotation.allFinite());
    check(std::isfinite(e.t_s));
    for (const skein::ReceivedLink& l : e.z.links) check(!l.sigma_m || (std::isfinite(*l.sigma_m) && *l.sigma_m > 0.0));
    for (const skein::ReceivedLink& l : e.z.links) check(0 <= l.i && l.i < l.j && l.j <= scenario().uav_count());
  }
}

void read_commands(std::istream& in, const skein::LogReaderOptions& o) {
  skein::CommandLogReader log(in, "fuzz.csv", scenario().dimension, scenario().uav_count(), o);
  for (skein::CommandEpoch c; log.next(c);) check(c.steps.allFinite() && (!c.user_step || c.user_step->allFinite()));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::uint8_t mode = data[0];
  std::istringstream in(std::string(reinterpret_cast<const char*>(data) + 1, size - 1));
  skein::LogReaderOptions o;
  o.skip_bad = mode & 1;
  o.max_line_bytes = 256;  // small, so that the long-line paths are reached
  if (mode & 4) o.window_s = 0.05;
  if (mode & 8) o.first_window_s = 0.05;
  try {
    if (mode & 2) read_commands(in, o);
    else read_measurements(in, o);
  } catch (const skein::InputError&) {
  }
  return 0;
}
