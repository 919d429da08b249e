// Step timeline tracing for latency work (off unless CAS_DDS_TRACE names a
// folder): each process records (event, step, robot, CLOCK_MONOTONIC ns) in
// memory and writes <folder>/<pid>.trace at exit, one "event step robot ns"
// line per record. The clock is the machine's, so the files of all the
// processes of a run line up (bench/trace_steps.py reads them).
#pragma once

#include <cstdint>

namespace cas_dds::trace {
bool enabled();
void mark(const char* event, std::uint32_t step, std::uint32_t robot);
// Writes the records now (a node that leaves without static destructors:
// cas_dds::exit_after_run); later marks are not recorded.
void flush();
}  // namespace cas_dds::trace
