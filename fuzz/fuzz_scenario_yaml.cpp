// The scenario loader on arbitrary YAML text: it must return a scenario or
// throw ConfigError, never crash, hang or throw anything else; and a scenario
// it accepts must round-trip through to_yaml unchanged (checked for one input
// in eight: yaml-cpp takes ~3 ms to parse the full to_yaml text, and most
// inputs are small).
#include <cstddef>
#include <cstdint>
#include <string>

#include "cas/config.hpp"
#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  cas::Scenario s;
  try {
    s = cas::parse_scenario(text, "fuzz.yaml");
  } catch (const cas::ConfigError&) {
    return 0;
  }
  if (size % 8 != 0) return 0;
  const std::string yaml = cas::to_yaml(s);
  cas::Scenario again;
  try {
    again = cas::parse_scenario(yaml, "round-trip.yaml");
  } catch (const cas::ConfigError&) {
    cas::fuzz::require(false, "an accepted scenario's to_yaml is refused");
  }
  cas::fuzz::require(cas::to_yaml(again) == yaml, "to_yaml(parse(to_yaml(s))) == to_yaml(s)");
  return 0;
}
