#include "run_recorder.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "cas/run_id.hpp"


namespace cas {

namespace {

std::string base64(const std::string& in) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out((in.size() + 2) / 3 * 4, '=');
  const auto* p = reinterpret_cast<const unsigned char*>(in.data());
  std::size_t i = 0, o = 0;
  for (; i + 3 <= in.size(); i += 3, o += 4) {
    const std::uint32_t v = (p[i] << 16) | (p[i + 1] << 8) | p[i + 2];
    out[o] = kAlphabet[v >> 18], out[o + 1] = kAlphabet[(v >> 12) & 63];
    out[o + 2] = kAlphabet[(v >> 6) & 63], out[o + 3] = kAlphabet[v & 63];
  }
  if (i < in.size()) {
    const std::uint32_t v = (p[i] << 16) | (i + 1 < in.size() ? p[i + 1] << 8 : 0);
    out[o] = kAlphabet[v >> 18], out[o + 1] = kAlphabet[(v >> 12) & 63];
    if (i + 1 < in.size()) out[o + 2] = kAlphabet[(v >> 6) & 63];
  }
  return out;
}

// foxglove.NumericType
constexpr int kUint8 = 1, kFloat32 = 7;

// A number as metrics.csv writes it (shortest round trip); JSON has no
// infinities or NaN: null.
std::string num(double v) { return std::isfinite(v) ? fmt::format("{}", v) : "null"; }

std::string stamp(std::uint64_t t_ns) {
  return fmt::format(R"({{"sec":{},"nsec":{}}})", t_ns / 1'000'000'000, t_ns % 1'000'000'000);
}

std::string pose(double x, double y, double z = 0) {
  return fmt::format(R"({{"position":{{"x":{},"y":{},"z":{}}},"orientation":{{"x":0,"y":0,"z":0,"w":1}}}})", num(x),
                     num(y), num(z));
}

std::string colour(double r, double g, double b, double a) {
  return fmt::format(R"({{"r":{},"g":{},"b":{},"a":{}}})", num(r), num(g), num(b), num(a));
}

// A SceneEntity with the given primitives (JSON arrays' contents).
std::string entity(std::uint64_t t_ns, const std::string& id, const std::string& metadata, const std::string& spheres,
                   const std::string& cylinders, const std::string& lines, const std::string& texts,
                   const std::string& cubes = "") {
  return fmt::format(
      R"({{"timestamp":{},"frame_id":"map","id":"{}","lifetime":{{"sec":0,"nsec":0}},"frame_locked":false,)"
      R"("metadata":[{}],"arrows":[],"cubes":[{}],"spheres":[{}],"cylinders":[{}],"lines":[{}],"triangles":[],)"
      R"("texts":[{}],"models":[]}})",
      stamp(t_ns), id, metadata, cubes, spheres, cylinders, lines, texts);
}

std::string text(double x, double y, double z, const std::string& label) {
  return fmt::format(R"({{"pose":{},"billboard":true,"font_size":14,"scale_invariant":true,"color":{},"text":"{}"}})",
                     pose(x, y, z), colour(1, 1, 1, 1), label);
}

// JSON Schemas of the messages (jsonschema encoding): Foxglove's for its
// well-known names (the fields this recording uses, with their types), ours
// for the metrics.
const std::string kTime =
    R"({"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}})";
const std::string kVec3 =
    R"({"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}})";
const std::string kPose = R"({"type":"object","properties":{"position":)" + kVec3 +
                          R"(,"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}})";
const std::string kColor =
    R"({"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}})";

std::string grid_schema() {
  return R"({"title":"foxglove.Grid","description":"A 2D grid of data","type":"object","properties":{"timestamp":)" +
         kTime + R"(,"frame_id":{"type":"string"},"pose":)" + kPose +
         R"(,"column_count":{"type":"integer","minimum":0},"cell_size":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"}}},)"
         R"("row_stride":{"type":"integer","minimum":0},"cell_stride":{"type":"integer","minimum":0},)"
         R"("fields":{"type":"array","items":{"type":"object","properties":{"name":{"type":"string"},"offset":{"type":"integer","minimum":0},"type":{"type":"integer","description":"foxglove.NumericType: 1 UINT8, 7 FLOAT32"}}}},)"
         R"("data":{"type":"string","contentEncoding":"base64"}}})";
}

std::string scene_schema() {
  const std::string primitive = R"({"type":"object","properties":{"pose":)" + kPose + R"(,"size":)" + kVec3 +
                                R"(,"color":)" + kColor + "}}";
  const std::string line = R"({"type":"object","properties":{"type":{"type":"integer","description":"0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},"pose":)" +
                           kPose + R"(,"thickness":{"type":"number"},"scale_invariant":{"type":"boolean"},"points":{"type":"array","items":)" +
                           kVec3 + R"(},"color":)" + kColor +
                           R"(,"colors":{"type":"array","items":)" + kColor +
                           R"(},"indices":{"type":"array","items":{"type":"integer"}}}})";
  const std::string txt = R"({"type":"object","properties":{"pose":)" + kPose +
                          R"(,"billboard":{"type":"boolean"},"font_size":{"type":"number"},"scale_invariant":{"type":"boolean"},"color":)" +
                          kColor + R"(,"text":{"type":"string"}}})";
  const std::string any = R"({"type":"array","items":{"type":"object"}})";
  const std::string ent =
      R"({"type":"object","properties":{"timestamp":)" + kTime +
      R"(,"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":)" + kTime +
      R"(,"frame_locked":{"type":"boolean"},"metadata":{"type":"array","items":{"type":"object","properties":{"key":{"type":"string"},"value":{"type":"string"}}}},)"
      R"("arrows":)" + any + R"(,"cubes":{"type":"array","items":)" + primitive + R"(},"spheres":{"type":"array","items":)" +
      primitive + R"(},"cylinders":{"type":"array","items":)" + primitive + R"(},"lines":{"type":"array","items":)" + line +
      R"(},"triangles":)" + any + R"(,"texts":{"type":"array","items":)" + txt + R"(},"models":)" + any + "}}";
  return R"({"title":"foxglove.SceneUpdate","description":"An update to the entities displayed in a 3D scene","type":"object","properties":{)"
         R"("deletions":{"type":"array","items":{"type":"object","properties":{"timestamp":)" +
         kTime + R"(,"type":{"type":"integer"},"id":{"type":"string"}}}},"entities":{"type":"array","items":)" + ent + "}}}";
}

std::string log_schema() {
  return R"({"title":"foxglove.Log","description":"A log message","type":"object","properties":{"timestamp":)" + kTime +
         R"(,"level":{"type":"integer","description":"1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},"message":{"type":"string"},)"
         R"("name":{"type":"string"},"file":{"type":"string"},"line":{"type":"integer","minimum":0}}})";
}

std::string metrics_schema() {
  return R"({"title":"cas.Metrics","description":"One row of metrics.csv: the scores of the fused map at a step, see docs/programs.md","type":"object","properties":{)"
         R"("step":{"type":"integer"},"error_bound":{"type":"number"},"empirical_error":{"type":"number"},)"
         R"("robots_connected":{"type":"integer"},"error_probability":{"type":"number"},"error_probability_halfwidth":{"type":"number"}}})";
}

template <typename T>
void put_le(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // x86-64 and aarch64 are little-endian, as foxglove.Grid's data is
  out.append(b, sizeof(T));
}

std::string floats(const std::vector<double>& v) {
  std::string out;
  out.reserve(v.size() * 4);
  for (double x : v) put_le(out, static_cast<float>(x));
  return out;
}

std::string bytes(const std::vector<std::uint8_t>& v) { return std::string(v.begin(), v.end()); }

}  // namespace

std::uint32_t RunRecorder::grid_stride(const Scenario& s) {
  const double cells = static_cast<double>(Grid(s.workspace).size());
  return static_cast<std::uint32_t>(std::max(1.0, std::ceil(cells * s.steps / kGridCellBudget)));
}

RunRecorder::RunRecorder(const std::filesystem::path& dir, const Scenario& s, mcap::Writer w)
    : dir_(dir), s_(s), grid_(s.workspace), stride_(grid_stride(s)), writer_(std::move(w)) {
  auto& m = writer_;
  const auto grid = m.add_schema("foxglove.Grid", "jsonschema", grid_schema());
  const auto scene = m.add_schema("foxglove.SceneUpdate", "jsonschema", scene_schema());
  const auto metrics = m.add_schema("cas.Metrics", "jsonschema", metrics_schema());
  const auto log = m.add_schema("foxglove.Log", "jsonschema", log_schema());
  ch_.power = m.add_channel(grid, "/channel/power_db", "json");
  ch_.connected = m.add_channel(grid, "/channel/connected", "json");
  ch_.truth = m.add_channel(grid, "/map/truth", "json");
  ch_.base = m.add_channel(scene, "/base_station", "json");
  ch_.fused = m.add_channel(grid, "/map/fused", "json");
  ch_.bound = m.add_channel(grid, "/map/error_bound", "json");
  ch_.perr = m.add_channel(grid, "/map/error_probability", "json");
  ch_.robots = m.add_channel(scene, "/robots", "json");
  ch_.metrics = m.add_channel(metrics, "/metrics", "json");
  ch_.log = m.add_channel(log, "/log", "json");
  m.add_metadata("scenario", {{"yaml", resolved_yaml(s)}, {"step_period_ns", std::to_string(kStepPeriodNs)}});
}

RunRecorder::RunRecorder(const std::filesystem::path& dir, const Scenario& s, const ChannelField& field,
                         const BaseStation& bs)
    : RunRecorder(dir, s,
                  [&] {
                    std::error_code ec;
                    std::filesystem::create_directories(dir, ec);
                    // No version in the file: it is a function of the scenario and seed
                    // alone (summary.json records the version).
                    return mcap::Writer(dir / (std::string(kFileName) + ".part"), "", "cas");
                  }()) {
  const double pth = s.channel.noise_db + s.channel.snr_threshold_db;
  std::vector<double> power(grid_.size());
  std::vector<std::uint8_t> connected(grid_.size());
  for (Cell c = 0; c < grid_.size(); ++c) {
    power[c] = field.power_db(c);
    connected[c] = power[c] > pth ? 1 : 0;  // the emulator's rule: kept iff P > P_TH
  }
  writer_.write(ch_.power, 0, grid_json(0, floats(power), 4, kFloat32, "power_db"));
  writer_.write(ch_.connected, 0, grid_json(0, bytes(connected), 1, kUint8, "connected"));
  writer_.write(ch_.truth, 0, grid_json(0, bytes(bs.ground_truth()), 1, kUint8, "target"));
  const auto& b = s.base_station.position_m;
  writer_.write(ch_.base, 0,
                R"({"deletions":[],"entities":[)" +
                    entity(0, "base_station", fmt::format(R"({{"key":"power_threshold_db","value":"{}"}})", num(pth)),
                           "", "", "", text(b[0], b[1], 1.2, "base station"),
                           fmt::format(R"({{"pose":{},"size":{{"x":0.8,"y":0.8,"z":0.8}},"color":{}}})",
                                       pose(b[0], b[1], 0.4), colour(0.95, 0.95, 0.95, 1))) +
                    "]}");
  log(0, fmt::format("scenario {}, seed {}, strategy {}, {} robots, {} steps, P_TH {} dB", s.name, s.seed,
                     s.planner.strategy, s.robots.size(), s.steps, num(pth)));
  writer_.close_chunk();
}

RunRecorder::RunRecorder(const std::filesystem::path& dir, const Scenario& s, std::uint32_t last_step)
    : RunRecorder(dir, s, [&] {
        const auto part = dir / (std::string(kFileName) + ".part");
        const auto done = dir / kFileName;
        std::error_code ec;
        // Killed after the rename: the finished file is continued (its
        // summary cut) and finished again.
        if (!std::filesystem::exists(part, ec) && std::filesystem::exists(done, ec))
          std::filesystem::rename(done, part);
        return mcap::Writer::resume(part, last_step * kStepPeriodNs);
      }()) {
  if (writer_.end_time() != last_step * kStepPeriodNs)
    throw std::runtime_error(fmt::format("cannot resume {}: it records up to step {}, the checkpoint needs step {}",
                                         (dir / kFileName).string() + ".part", writer_.end_time() / kStepPeriodNs,
                                         last_step));
}

std::string RunRecorder::grid_json(std::uint64_t t_ns, const std::string& data, int cell_bytes, int type,
                                   const char* field) const {
  const int nx = grid_.nx();
  return fmt::format(
      R"({{"timestamp":{},"frame_id":"map","pose":{},"column_count":{},"cell_size":{{"x":{},"y":{}}},"row_stride":{},)"
      R"("cell_stride":{},"fields":[{{"name":"{}","offset":0,"type":{}}}],"data":"{}"}})",
      stamp(t_ns), pose(0, 0), nx, num(grid_.cell_m()), num(grid_.cell_m()), nx * cell_bytes, cell_bytes, field, type,
      base64(data));
}

void RunRecorder::log(std::uint64_t t_ns, const std::string& line) {
  writer_.write(ch_.log, t_ns,
                fmt::format(R"({{"timestamp":{},"level":2,"message":"{}","name":"cas","file":"","line":0}})",
                            stamp(t_ns), line));
}

void RunRecorder::record_step(const StepStatus& st, const BaseStation& bs, bool flush) {
  const std::uint32_t k = st.step;
  const std::uint64_t t = k * kStepPeriodNs;
  // The dynamic grids: at step 1, then at the steps the stride allows (every
  // step but for very large grids, and the last) if a kept map arrived
  // since the one before. Decided from the base station's state alone
  // (each robot's last kept step), so that a resumed run decides the same.
  const std::uint32_t steps = static_cast<std::uint32_t>(s_.steps);
  if (k == 1 || k == steps || k % stride_ == 0) {
    const std::uint32_t prev = std::max<std::uint32_t>(1, (k - 1) / stride_ * stride_);
    bool changed = k == 1;
    for (const auto& r : bs.records()) changed = changed || r.kept_step > prev;
    if (changed) {
      writer_.write(ch_.fused, t, grid_json(t, bytes(bs.fused_decisions()), 1, kUint8, "target"));
      writer_.write(ch_.bound, t, grid_json(t, floats(bs.error_bound_map()), 4, kFloat32, "error_bound"));
      writer_.write(ch_.perr, t, grid_json(t, floats(bs.error_probability_map()), 4, kFloat32, "error_probability"));
    }
  }
  // The robots: where each sensed and transmitted, connected or not, its
  // sensing disk, and its link to the base station coloured by the power
  // there (red 10 dB below P_TH, yellow at it, green 10 dB above).
  const double pth = s_.channel.noise_db + s_.channel.snr_threshold_db;
  const auto& b = s_.base_station.position_m;
  const double r = s_.sensing.range_m;
  std::string entities;
  for (const auto& row : bs.last_rows()) {
    const double q = std::clamp((row.power_db - pth + 10) / 20, 0.0, 1.0);
    const std::string meta = fmt::format(R"({{"key":"connected","value":"{}"}},{{"key":"power_db","value":"{}"}})",
                                         row.connected ? 1 : 0, num(row.power_db));
    const std::string body = fmt::format(R"({{"pose":{},"size":{{"x":0.6,"y":0.6,"z":0.6}},"color":{}}})",
                                         pose(row.x_m, row.y_m, 0.3),
                                         row.connected ? colour(0.1, 0.75, 0.2, 1) : colour(0.9, 0.2, 0.1, 1));
    const std::string disk = fmt::format(R"({{"pose":{},"size":{{"x":{},"y":{},"z":0.02}},"bottom_scale":1,"top_scale":1,"color":{}}})",
                                         pose(row.x_m, row.y_m, 0.01), num(2 * r), num(2 * r), colour(0.3, 0.5, 1, 0.25));
    const std::string link = fmt::format(
        R"({{"type":0,"pose":{},"thickness":0.08,"scale_invariant":false,"points":[{{"x":{},"y":{},"z":0.3}},{{"x":{},"y":{},"z":0.4}}],)"
        R"("color":{},"colors":[],"indices":[]}})",
        pose(0, 0), num(row.x_m), num(row.y_m), num(b[0]), num(b[1]),
        colour(std::min(1.0, 2 * (1 - q)), std::min(1.0, 2 * q), 0, row.connected ? 1 : 0.35));
    if (!entities.empty()) entities += ",";
    entities += entity(t, fmt::format("robot/{}", row.robot), meta, body, disk, link,
                       text(row.x_m, row.y_m, 1.0, fmt::format("robot {}", row.robot)));
  }
  writer_.write(ch_.robots, t, R"({"deletions":[],"entities":[)" + entities + "]}");
  writer_.write(ch_.metrics, t,
                fmt::format(R"({{"step":{},"error_bound":{},"empirical_error":{},"robots_connected":{},)"
                            R"("error_probability":{},"error_probability_halfwidth":{}}})",
                            k, num(st.error_bound), num(st.empirical_error), st.robots_connected,
                            num(st.error_probability), num(st.error_probability_halfwidth)));
  log(t, fmt::format("step {}: bound {:.5f}, error {:.5f}, {} of {} connected", k, st.error_bound, st.empirical_error,
                     st.robots_connected, bs.records().size()));
  for (std::size_t i = 0; i < bs.records().size(); ++i) {
    const auto& rec = bs.records()[i];
    if (rec.first_connected_step && *rec.first_connected_step == k)
      log(t, fmt::format("robot {} connected for the first time", i));
    if (rec.lost_at_step && *rec.lost_at_step == k) log(t, fmt::format("robot {} lost", i));
  }
  if (k == steps)
    log(t, fmt::format("last step: time-averaged bound {:.5f}, time-averaged error {:.5f}", bs.mean_error_bound(),
                       bs.mean_empirical_error()));
  writer_.close_chunk();
  if (flush) writer_.flush();
}

void RunRecorder::finish() {
  writer_.finish();
  const auto part = dir_ / (std::string(kFileName) + ".part");
  std::error_code ec;
  std::filesystem::rename(part, dir_ / kFileName, ec);
  if (ec) throw std::runtime_error("cannot rename " + part.string() + ": " + ec.message());
}

void RunRecorder::discard() {
  std::error_code ec;
  std::filesystem::remove(dir_ / (std::string(kFileName) + ".part"), ec);
}

}  // namespace cas
