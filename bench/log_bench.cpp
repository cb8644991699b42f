// The measurement log reader's rate (io/measurement_log.h): a log written by the writer for N
// UAVs (every pair ranging, plus the baseline and pose rows), held in memory, read epoch by
// epoch. items/s = lines/s; bytes/s of CSV text.
#include <benchmark/benchmark.h>

#include <random>
#include <sstream>
#include <string>

#include "skein/io/measurement_log.h"
#include "skein/io/readings.h"
#include "skein/io/scenario.h"

namespace {

using namespace skein;

Scenario grid(int n) {
  return parse_scenario("uavs:\n  start: {shape: grid, spacing: 2, count: " + std::to_string(n) + "}\n", "<bench>");
}

/// `epochs` epochs of every pair's range for the scenario's swarm; returns the text and its lines.
std::string log_text(const Scenario& s, int epochs, long long& lines) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(1.0, 30.0);
  std::ostringstream out;
  MeasurementLogWriter w(out);
  const int nodes = s.uav_count() + 1;
  Received z;
  for (int a = 0; a < nodes; ++a)
    for (int b = a + 1; b < nodes; ++b) z.links.push_back({a, b, std::nullopt, std::nullopt});
  z.range.resize(static_cast<Eigen::Index>(z.links.size()));
  const Points world = s.with_user(s.start);
  const RelativeFrame frame = *relative_frame(world);
  for (int k = 0; k < epochs; ++k) {
    for (Eigen::Index l = 0; l < z.range.size(); ++l) z.range[l] = u(rng);
    w.write(k, 0.1 * k, z, 2.0, frame);
  }
  lines = 2 + static_cast<long long>(epochs) * (static_cast<long long>(z.links.size()) + 5);
  return out.str();
}

void BM_MeasurementLogRead(benchmark::State& state) {
  const Scenario s = grid(static_cast<int>(state.range(0)));
  long long lines = 0;
  const std::string text = log_text(s, state.range(0) >= 100 ? 20 : 2000, lines);
  const ReadingsModel model = ReadingsModel::from(s);
  for (auto _ : state) {
    std::istringstream in(text);
    MeasurementLogReader log(in, "<bench>", model);
    Epoch e;
    long long epochs = 0;
    while (log.next(e)) ++epochs;
    benchmark::DoNotOptimize(epochs);
  }
  state.SetItemsProcessed(state.iterations() * lines);
  state.SetBytesProcessed(state.iterations() * static_cast<long long>(text.size()));
}
BENCHMARK(BM_MeasurementLogRead)->Arg(9)->Arg(100)->Unit(benchmark::kMillisecond);

}  // namespace
