// The live stream's flags (live_server.hpp, cas::live::Flags) on a CLI11 app:
// the same in cas_sim and the base station.
#pragma once

#include <CLI/CLI.hpp>

#include "live_server.hpp"

namespace cas::live {

inline void add_flags(CLI::App& app, Flags& f) {
  app.add_option("--live", f.live,
                 "stream the run live ([HOST:]PORT; HOST 127.0.0.1 unless given; PORT 0 picks one): the Foxglove "
                 "WebSocket protocol, and a page at http://HOST:PORT/");
  app.add_option("--pace", f.pace, "steps per second at most (default 10 with --live, else full speed; 0 = full speed)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--live-wait", f.wait, "--live: step 1 waits until a client (a viewer) has subscribed");
  app.add_option("--live-buffer-mb", f.buffer_mb, "--live: drop a client further behind than this many MiB (32)");
}

}  // namespace cas::live
