// --set strings on the default scenario (the paper's values; an empty text,
// as yaml-cpp takes ~3 ms for the commented paper.yaml): each input line is
// one KEY=VALUE. The loader returns a scenario or throws ConfigError, nothing
// else.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "cas/config.hpp"
#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::string> sets;
  std::string line;
  for (std::size_t i = 0; i <= size; ++i) {
    if (i == size || data[i] == '\n') {
      if (!line.empty()) sets.push_back(line);
      line.clear();
      if (sets.size() == 8) break;
    } else {
      line.push_back(static_cast<char>(data[i]));
    }
  }
  try {
    const cas::Scenario s = cas::parse_scenario("", "defaults", sets);
    cas::fuzz::require(!s.robots.empty() && s.robots.size() <= cas::kMaxRobots, "robots within the documented range");
    cas::fuzz::require(s.steps >= 1, "steps >= 1");
  } catch (const cas::ConfigError&) {
  }
  return 0;
}
