#include "channel_inputs.hpp"

#include <fmt/format.h>

#include <cmath>

#include "cas/channel_fit.hpp"
#include "cas/predictor.hpp"
#include "cas/validate.hpp"

namespace cas {
namespace {

const std::vector<std::string> kSampleColumns{"x_m", "y_m", "power_db"};
const std::vector<std::string> kQueryColumns{"x_m", "y_m"};

// The CSV reader's errors are bad input.
template <class F>
CsvTable read_csv(F read) {
  try {
    return read();
  } catch (const std::runtime_error& e) {
    throw InputError(e.what());
  }
}

// Every point must lie in the closed workspace.
void check_inside(const CsvTable& t, const std::string& name, const char* what, const Scenario& s) {
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const auto& r = t.rows[i];
    if (!(r[0] >= 0 && r[1] >= 0 && r[0] <= s.workspace.width_m && r[1] <= s.workspace.height_m))
      throw InputError(fmt::format("{}:{}: {} at ({}, {}) is outside the workspace [0, {}] x [0, {}] m", name,
                                   t.lines[i], what, r[0], r[1], s.workspace.width_m, s.workspace.height_m));
  }
}

ChannelSamples samples_of(const CsvTable& t, const std::string& name, const Scenario& s) {
  check_inside(t, name, "sample", s);
  ChannelSamples out;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const auto& r = t.rows[i];
    if (!(std::abs(r[2]) <= kMaxMessagePowerDb))
      throw InputError(
          fmt::format("{}:{}: field 'power_db' {} is outside +-{} dB", name, t.lines[i], r[2], kMaxMessagePowerDb));
    out.pos.push_back({r[0], r[1]});
    out.value.push_back(r[2]);
  }
  // The one minimum of fit and predict (and of the robots' ml fit): samples
  // in one cell are one site (channel_fit.hpp).
  const std::size_t sites = group_by_cell(s, out.pos, out.value).pos.size();
  if (sites < kMinMlSamples)
    throw InputError(fmt::format("{}: at least {} samples at distinct cells are needed, got {} (of {} samples)", name,
                                 kMinMlSamples, sites, out.pos.size()));
  return out;
}

}  // namespace

ChannelSamples read_channel_samples(std::istream& in, const std::string& name, const Scenario& s) {
  return samples_of(read_csv([&] { return read_numeric_csv(in, name, kSampleColumns); }), name, s);
}

ChannelSamples read_channel_samples(const std::string& path, const Scenario& s) {
  return samples_of(read_csv([&] { return read_numeric_csv(path, kSampleColumns); }), path, s);
}

CsvTable read_channel_queries(std::istream& in, const std::string& name, const Scenario& s) {
  CsvTable t = read_csv([&] { return read_numeric_csv(in, name, kQueryColumns); });
  check_inside(t, name, "query", s);
  return t;
}

CsvTable read_channel_queries(const std::string& path, const Scenario& s) {
  CsvTable t = read_csv([&] { return read_numeric_csv(path, kQueryColumns); });
  check_inside(t, path, "query", s);
  return t;
}

}  // namespace cas
