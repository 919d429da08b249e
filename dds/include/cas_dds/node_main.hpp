// The part of main() every node shares: parse the command line, set up
// logging and signals, run the node, and turn what it throws into the
// documented exit status (catch once, at the boundary).
#pragma once

#include <spdlog/spdlog.h>

#include <functional>
#include <string>

#include "cas/config.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/trace.hpp"

namespace cas_dds {

// `role` names the logger (it may depend on parsed flags, hence a function).
inline int node_main(CLI::App& app, int argc, char** argv, const NodeOptions& opt,
                     const std::function<std::string()>& role, const std::function<int()>& run) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitBadInput;
  }
  trace::mark("up_main", 0, 0);  // the process's start (CAS_DDS_TRACE)
  init_logging(role(), opt.verbose, opt.quiet);
  install_signal_handlers();
  start_stall_watchdog(opt.stall_timeout_s);
  set_teardown_limit(opt.teardown_timeout_s);
  int rc = kExitFailure;
  try {
    rc = run();  // the node, its participant and its files are gone when it returns
  } catch (const cas::ConfigError& e) {
    spdlog::error("{}", e.what());
    rc = kExitBadInput;
  } catch (const std::invalid_argument& e) {  // bad id, domain, flag value
    spdlog::error("{}", e.what());
    rc = kExitBadInput;
  } catch (const DuplicateIdentity& e) {
    spdlog::error("{}", e.what());
    rc = kExitDuplicate;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    rc = kExitFailure;
  }
  return exit_after_run(rc);
}

}  // namespace cas_dds
