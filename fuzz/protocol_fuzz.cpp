// libFuzzer entry point: skein serve's message parser (io/protocol.h) on arbitrary bytes, its
// epochs through the epoch conversion (io/readings.h) as the server runs them. A Message or an
// InputError is the contract, each refused reading a ReadingProblem; a parsed epoch written
// back (write_epoch_message) parses to the same readings. Anything else is a finding.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "skein/core/error.h"
#include "skein/io/protocol.h"
#include "skein/io/readings.h"

namespace {

skein::ReadingsModel model(int dimension, skein::RangingNoise noise) {
  skein::ReadingsModel m;
  m.dimension = dimension;
  m.noise = noise;
  m.uav_count = 9;
  m.model = dimension == 3 ? skein::SensingModel::hybrid : skein::SensingModel::ranging;
  m.reference_power_dbm = -40.0;
  m.launch_baseline_m = 10.0;
  m.launch_frame.origin = skein::Vec::Zero(dimension);
  m.launch_frame.rotation = Eigen::MatrixXd::Identity(dimension, dimension);
  return m;
}

/// Whether `back` (written and parsed again) is `sent`; a non-finite value travels as null,
/// read back as NaN, and a non-finite σ as null, read back as none.
bool same(const skein::Reading& back, const skein::Reading& sent) {
  const bool value = std::isfinite(sent.value) ? back.value == sent.value : std::isnan(back.value);
  const bool sigma = sent.sigma && std::isfinite(*sent.sigma) ? back.sigma == sent.sigma : !back.sigma;
  return back.i == sent.i && back.j == sent.j && back.kind == sent.kind && value && back.los == sent.los && sigma;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (int dimension : {2, 3}) {
    skein::Message m;
    try {
      m = skein::parse_message(text, dimension, 9);
    } catch (const skein::InputError&) {
      continue;
    }
    if (m.type != skein::MessageType::epoch) continue;
    const skein::Message back = skein::parse_message(skein::write_epoch_message(m.epoch), dimension, 9);
    if (back.epoch.readings.size() != m.epoch.readings.size()) std::abort();
    for (std::size_t r = 0; r < m.epoch.readings.size(); ++r)
      if (!same(back.epoch.readings[r], m.epoch.readings[r])) std::abort();
    // Ranges are finite; under the lognormal law also positive (the gaussian law z = d + v
    // draws ranges ≤ 0, and they are accepted: docs/logs.md).
    for (const auto noise : {skein::RangingNoise::gaussian, skein::RangingNoise::lognormal}) {
      skein::EpochAssembler assembler(model(dimension, noise));
      if (assembler.begin(m.epoch.k, m.epoch.t_s)) continue;
      for (const skein::Reading& r : m.epoch.readings) (void)assembler.add(r);
      skein::Epoch epoch;
      std::vector<skein::ReadingProblem> incomplete;
      assembler.finish(epoch, &incomplete);
      for (Eigen::Index l = 0; l < epoch.z.range.size(); ++l)
        if (!std::isfinite(epoch.z.range[l]) ||
            (noise == skein::RangingNoise::lognormal && epoch.z.range[l] <= 0.0))
          std::abort();
    }
  }
  return 0;
}
