// The asynchronous tracker (sim/replay.h over a version 3 log, sim/twr.h): a 10-UAV swarm
// ranging all 55 pairs one exchange at a time at 25 Hz each (1375 readings/s), `seconds` of it
// held in memory as CSV and tracked in time order with estimates at 10 Hz. The time is per
// reading (items/s = readings/s), the log's parsing included; real time is 1375 readings/s,
// 727 µs a reading.
#include <benchmark/benchmark.h>

#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "skein/io/measurement_log.h"
#include "skein/io/scenario.h"
#include "skein/sim/reference.h"
#include "skein/sim/replay.h"
#include "skein/sim/twr.h"

namespace {

using namespace skein;

Scenario twr_swarm() {
  Scenario s = parse_scenario(
      "uavs:\n  start: {shape: grid, spacing: 2, count: 10, columns: 5}\n  reference: auto\n"
      "sensing:\n  model: ranging\n  ranging: {law: additive, sigma_m: 0.1, sigma_per_m: 0}\n",
      "<bench>");
  resolve_reference(s, "<bench>");
  return s;
}

/// `seconds` of TWR over the hovering swarm as an asynchronous log; `readings` its ranges.
std::string twr_log(const Scenario& s, double seconds, long long& readings) {
  std::ostringstream text;
  LogWriterOptions o;
  o.asynchronous = true;
  MeasurementLogWriter writer(text, o);
  const Points world = s.with_user(s.start);
  const Points truth = relative_frame(world)->to_relative(world);
  std::mt19937_64 rng(1);
  TwrOptions twr;
  twr.duration_s = seconds;
  std::vector<Reading> one(1);
  readings = 0;
  simulate_twr(SensorModel::from(s.sensing), {}, [&](double) { return truth; }, s.uav_count() + 1, twr, rng,
               [&](double t, const Reading& r) {
                 one[0] = r;
                 writer.write(0, t, one);
                 readings += r.kind == ReadingKind::range_m;
               });
  return text.str();
}

void BM_AsyncTrackPerReading(benchmark::State& state) {
  const Scenario s = twr_swarm();
  long long readings = 0;
  const std::string text = twr_log(s, 4.0, readings);
  ReplayOptions options;
  options.rate_hz = 10.0;
  options.process_noise_m_per_sqrt_s = 0.3;
  long long estimates = 0;
  for (auto _ : state) {
    std::istringstream in(text);
    MeasurementLogReader log(in, "bench.csv", ReadingsModel::from(s));
    track(s, log, nullptr, [&](const EpochEstimate&) { ++estimates; }, options);
  }
  state.SetItemsProcessed(state.iterations() * readings);
  state.counters["s_per_reading"] = benchmark::Counter(
      static_cast<double>(readings), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  benchmark::DoNotOptimize(estimates);
}
BENCHMARK(BM_AsyncTrackPerReading)->Unit(benchmark::kMillisecond);

}  // namespace
