// The CSV readers of cas_channel (samples and queries): the first byte picks
// the reader, the rest is the file. They return rows that hold what they
// promise, or throw InputError, never anything else.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include "cas/validate.hpp"
#include "channel_inputs.hpp"
#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const cas::Scenario& s = cas::fuzz::paper();
  std::istringstream in(std::string(reinterpret_cast<const char*>(data) + 1, size - 1));
  auto inside = [&](double x, double y) {
    return x >= 0 && y >= 0 && x <= s.workspace.width_m && y <= s.workspace.height_m;
  };
  try {
    if (data[0] & 1) {
      const auto smp = cas::read_channel_samples(in, "fuzz.csv", s);
      cas::fuzz::require(smp.pos.size() >= 3 && smp.pos.size() == smp.value.size(), "sample count");
      for (std::size_t i = 0; i < smp.pos.size(); ++i) {
        cas::fuzz::require(inside(smp.pos[i][0], smp.pos[i][1]), "samples inside the workspace");
        cas::fuzz::require(std::abs(smp.value[i]) <= cas::kMaxMessagePowerDb, "sample powers bounded");
      }
    } else {
      const auto q = cas::read_channel_queries(in, "fuzz.csv", s);
      cas::fuzz::require(q.rows.size() == q.lines.size(), "a line per row");
      for (const auto& r : q.rows) cas::fuzz::require(r.size() == 2 && inside(r[0], r[1]), "queries inside");
    }
  } catch (const cas::InputError&) {
  }
  return 0;
}
