// A program using skein as a library: reads the installed paper-localization scenario, computes
// the anchor-free CRLB at its start positions and checks its RMSE against EXPECTED_RMSE (the
// installed CLI's `skein crlb --json` value, to the last bit); checks that a bad scenario reaches
// it as skein::InputError. Usage: consumer EXPECTED_RMSE
#include <cstdio>
#include <cstdlib>
#include <skein/skein.h>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer EXPECTED_RMSE\n");
    return 2;
  }
  const double expected = std::strtod(argv[1], nullptr);
  try {
    const skein::Scenario s = skein::load_scenario(SKEIN_SCENARIO);
    const skein::Points world = s.with_user(s.start);
    const auto frame = skein::relative_frame(world);
    if (!frame) {
      std::fprintf(stderr, "consumer: no relative frame in %s\n", SKEIN_SCENARIO);
      return 1;
    }
    const auto links = skein::links_within(world, s.obstacles, s.sensing.max_range_m);
    const skein::CrlbResult r =
        skein::anchor_free_crlb(frame->to_relative(world), links, skein::SensorModel::from(s.sensing));
    std::printf("uavs %d, rmse_m %.17g\n", s.uav_count(), r.rmse_m);
    if (r.rmse_m != expected) {
      std::fprintf(stderr, "consumer: RMSE %.17g differs from the CLI's %.17g\n", r.rmse_m, expected);
      return 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 1;
  }
  try {
    skein::parse_scenario("uavs: [", "<bad>");
    std::fprintf(stderr, "consumer: a bad scenario was accepted\n");
    return 1;
  } catch (const skein::InputError& e) {
    std::printf("bad scenario: %s\n", e.what());
  }
  return 0;
}
