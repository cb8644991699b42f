// libFuzzer entry point: parse_scenario on arbitrary bytes. A Scenario or an InputError is
// the contract; any other exception escapes and libFuzzer reports it, as it reports a crash,
// a sanitizer error, a timeout (scripts/fuzz.sh: -timeout=1) or memory beyond its limit.
#include <cstddef>
#include <cstdint>
#include <string>

#include "skein/io/scenario.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    (void)skein::parse_scenario(text, "fuzz.yaml");
  } catch (const skein::InputError&) {
  }
  return 0;
}
