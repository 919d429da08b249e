// The input files of cas_channel: channel samples (x_m,y_m,power_db) and
// query points (x_m,y_m), read and checked against the scenario. Separate from
// the program so the fuzz target (fuzz/fuzz_channel_csv.cpp) reads them the
// same way.
#pragma once

#include <istream>
#include <stdexcept>
#include <string>
#include <vector>

#include "cas/config.hpp"
#include "cas/csv.hpp"

namespace cas {

// Bad input (exit status 2): names the file, line and column.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ChannelSamples {
  std::vector<Point2> pos;
  std::vector<double> value;
};

// At least kMinMlSamples (5) distinct cells among the samples, each inside the closed workspace, with a power within
// +-kMaxMessagePowerDb (the bound of every power on the wire).
ChannelSamples read_channel_samples(std::istream& in, const std::string& name, const Scenario& s);
ChannelSamples read_channel_samples(const std::string& path, const Scenario& s);
// Query points inside the closed workspace.
CsvTable read_channel_queries(std::istream& in, const std::string& name, const Scenario& s);
CsvTable read_channel_queries(const std::string& path, const Scenario& s);

}  // namespace cas
