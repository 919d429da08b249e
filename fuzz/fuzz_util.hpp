// Shared by the fuzz targets: the paper scenario (loaded once), and a check
// that aborts, so a broken property is a crash libFuzzer records.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>

#include "cas/config.hpp"

namespace cas::fuzz {

inline const Scenario& paper() {
  static const Scenario s = load_scenario(CAS_SOURCE_DIR "/scenarios/paper.yaml");
  return s;
}

inline void require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz property violated: %s\n", what);
    std::abort();
  }
}

}  // namespace cas::fuzz
