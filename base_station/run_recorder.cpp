#include "run_recorder.hpp"

#include <fmt/compile.h>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "cas/run_id.hpp"


namespace cas {

namespace {

// Base64 (RFC 4648, padded), a 12-bit table: two lookups per three bytes.
std::string base64(const std::string& in) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  static const auto kPairs = [] {
    std::array<std::array<char, 2>, 4096> p{};
    for (int v = 0; v < 4096; ++v) p[v] = {kAlphabet[v >> 6], kAlphabet[v & 63]};
    return p;
  }();
  std::string out((in.size() + 2) / 3 * 4, '=');
  const auto* p = reinterpret_cast<const unsigned char*>(in.data());
  char* o = out.data();
  std::size_t i = 0;
  for (; i + 3 <= in.size(); i += 3, o += 4) {
    const std::uint32_t v = (p[i] << 16) | (p[i + 1] << 8) | p[i + 2];
    std::memcpy(o, kPairs[v >> 12].data(), 2);
    std::memcpy(o + 2, kPairs[v & 4095].data(), 2);
  }
  if (i < in.size()) {
    const std::uint32_t v = (p[i] << 16) | (i + 1 < in.size() ? p[i + 1] << 8 : 0);
    o[0] = kAlphabet[v >> 18], o[1] = kAlphabet[(v >> 12) & 63];
    if (i + 1 < in.size()) o[2] = kAlphabet[(v >> 6) & 63];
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

constexpr const char* kIdentity = R"("orientation":{"x":0,"y":0,"z":0,"w":1})";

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

std::vector<float> as_floats(const std::vector<double>& v) { return std::vector<float>(v.begin(), v.end()); }

std::string floats(const std::vector<float>& v) {
  std::string out(v.size() * sizeof(float), '\0');
  // foxglove.Grid's data is little-endian, as x86-64 and aarch64 are.
  std::memcpy(out.data(), v.data(), out.size());
  return out;
}

std::string changes_schema() {
  return R"({"title":"cas.GridChanges","description":"The cells of the fused map whose decision, error bound or error probability changed at a step, with their new values; applied to the last whole maps they give the maps of the step","type":"object","properties":{"timestamp":)" +
         kTime + R"(,"step":{"type":"integer"},"count":{"type":"integer","description":"cells changed"},)"
         R"("cells":{"type":"string","contentEncoding":"base64","description":"uint32 little-endian cell indices, row-major as foxglove.Grid's"},)"
         R"("fused":{"type":"string","contentEncoding":"base64","description":"uint8 decision per changed cell"},)"
         R"("error_bound":{"type":"string","contentEncoding":"base64","description":"float32 little-endian per changed cell"},)"
         R"("error_probability":{"type":"string","contentEncoding":"base64","description":"float32 little-endian per changed cell"}}})";
}

std::string bytes(const std::vector<std::uint8_t>& v) { return std::string(v.begin(), v.end()); }

}  // namespace

std::uint32_t RunRecorder::keyframe_period(const Scenario& s) {
  // At most kGridCellBudget / cells whole maps per channel (at least two:
  // step 1 and the last), one every `period` steps from step 1.
  const double cells = static_cast<double>(Grid(s.workspace).size());
  const double frames = std::max(2.0, std::floor(kGridCellBudget / cells));
  return static_cast<std::uint32_t>(std::max<double>(kKeyframePeriod, std::ceil(s.steps / (frames - 1))));
}

RunRecorder::RunRecorder(const std::filesystem::path& dir, const Scenario& s, const BaseStation& bs, mcap::Writer w,
                         RecordingSink* sink, bool keep_file)
    : dir_(dir),
      s_(s),
      grid_(s.workspace),
      period_(keyframe_period(s)),
      writer_(std::move(w)),
      fused_(bs.fused_decisions()),
      bound_(bs.error_bound_fixed()),
      perr_(bs.error_probability_fixed()),
      seen_(grid_.size(), 0),
      sink_(sink),
      keep_file_(keep_file) {
  auto& m = writer_;
  const auto grid = m.add_schema("foxglove.Grid", "jsonschema", grid_schema());
  const auto scene = m.add_schema("foxglove.SceneUpdate", "jsonschema", scene_schema());
  const auto metrics = m.add_schema("cas.Metrics", "jsonschema", metrics_schema());
  const auto log = m.add_schema("foxglove.Log", "jsonschema", log_schema());
  const auto changes = m.add_schema("cas.GridChanges", "jsonschema", changes_schema());
  using Keep = SinkChannel::Keep;
  const auto channel = [&](std::uint16_t schema, const char* schema_name, const std::string& schema_text,
                           const char* topic, Keep keep) {
    const std::uint16_t id = m.add_channel(schema, topic, "json");
    sink_channels_.push_back({id, topic, schema_name, schema_text, keep});
    return id;
  };
  const std::string grid_s = grid_schema(), scene_s = scene_schema();
  ch_.power = channel(grid, "foxglove.Grid", grid_s, "/channel/power_db", Keep::kLast);
  ch_.connected = channel(grid, "foxglove.Grid", grid_s, "/channel/connected", Keep::kLast);
  ch_.truth = channel(grid, "foxglove.Grid", grid_s, "/map/truth", Keep::kLast);
  ch_.base = channel(scene, "foxglove.SceneUpdate", scene_s, "/base_station", Keep::kLast);
  ch_.fused = channel(grid, "foxglove.Grid", grid_s, "/map/fused", Keep::kLast);
  ch_.bound = channel(grid, "foxglove.Grid", grid_s, "/map/error_bound", Keep::kLast);
  ch_.perr = channel(grid, "foxglove.Grid", grid_s, "/map/error_probability", Keep::kLast);
  ch_.changes = channel(changes, "cas.GridChanges", changes_schema(), "/map/changes", Keep::kSinceKeyframe);
  ch_.robots = channel(scene, "foxglove.SceneUpdate", scene_s, "/robots", Keep::kLast);
  ch_.metrics = channel(metrics, "cas.Metrics", metrics_schema(), "/metrics", Keep::kHistory);
  ch_.log = channel(log, "foxglove.Log", log_schema(), "/log", Keep::kHistory);
  m.add_metadata("scenario", {{"yaml", resolved_yaml(s)}, {"step_period_ns", std::to_string(kStepPeriodNs)}});
  if (sink_) sink_->channels(sink_channels_);
}

void RunRecorder::emit(std::uint16_t channel, std::uint64_t t_ns, std::string_view data, bool to_file) {
  if (to_file) writer_.write(channel, t_ns, data);
  if (sink_) sink_->message(channel, t_ns, data);
}

void RunRecorder::emit_static(const ChannelField& field, const BaseStation& bs, bool to_file) {
  const Scenario& s = s_;
  const double pth = s.channel.noise_db + s.channel.snr_threshold_db;
  std::vector<double> power(grid_.size());
  std::vector<std::uint8_t> connected(grid_.size());
  for (Cell c = 0; c < grid_.size(); ++c) {
    power[c] = field.power_db(c);
    connected[c] = power[c] > pth ? 1 : 0;  // the emulator's rule: kept iff P > P_TH
  }
  emit(ch_.power, 0, grid_json(0, floats(as_floats(power)), 4, kFloat32, "power_db"), to_file);
  emit(ch_.connected, 0, grid_json(0, bytes(connected), 1, kUint8, "connected"), to_file);
  emit(ch_.truth, 0, grid_json(0, bytes(bs.ground_truth()), 1, kUint8, "target"), to_file);
  const auto& b = s.base_station.position_m;
  emit(ch_.base, 0,
       R"({"deletions":[],"entities":[)" +
           entity(0, "base_station", fmt::format(R"({{"key":"power_threshold_db","value":"{}"}})", num(pth)), "", "",
                  "", text(b[0], b[1], 1.2, "base station"),
                  fmt::format(R"({{"pose":{},"size":{{"x":0.8,"y":0.8,"z":0.8}},"color":{}}})", pose(b[0], b[1], 0.4),
                              colour(0.95, 0.95, 0.95, 1))) +
           "]}",
       to_file);
  emit(ch_.log, 0,
       log_json(0, fmt::format("scenario {}, seed {}, strategy {}, {} robots, {} steps, P_TH {} dB", s.name, s.seed,
                               s.planner.strategy, s.robots.size(), s.steps, num(pth))),
       to_file);
  if (to_file) writer_.close_chunk();
  if (sink_) sink_->step_done(0);
}

RunRecorder::RunRecorder(const std::filesystem::path& dir, const Scenario& s, const ChannelField& field,
                         const BaseStation& bs, bool streamed, RecordingSink* sink, bool keep_file, bool worker,
                         bool defer)
    : RunRecorder(
          dir, s, bs,
          [&] {
            std::error_code ec;
            std::filesystem::create_directories(dir, ec);
            // No version in the file: it is a function of the scenario and seed
            // alone (summary.json records the version).
            return mcap::Writer(dir / (std::string(kFileName) + ".part"), "", "cas", streamed);
          }(),
          sink, keep_file) {
  emit_static(field, bs, true);
  // Held (cas_sim, studies): the steps' messages are made on a thread of
  // their own, in order, while the run goes on.
  held_ = !streamed;
  if (held_ && worker) worker_ = std::thread([this] { work(); });
  defer_ = held_ && !worker && defer;
}

RunRecorder::RunRecorder(const std::filesystem::path& dir, const Scenario& s, const BaseStation& bs,
                         std::uint32_t last_step, RecordingSink* sink, const ChannelField* field, bool keep_file)
    : RunRecorder(dir, s, bs, [&] {
        const auto part = dir / (std::string(kFileName) + ".part");
        const auto done = dir / kFileName;
        std::error_code ec;
        // Killed after the rename: the finished file is continued (its
        // summary cut) and finished again.
        if (!std::filesystem::exists(part, ec) && std::filesystem::exists(done, ec))
          std::filesystem::rename(done, part);
        return mcap::Writer::resume(part, last_step * kStepPeriodNs);
      }(), sink, keep_file) {
  if (writer_.end_time() != last_step * kStepPeriodNs)
    throw std::runtime_error(fmt::format("cannot resume {}: it records up to step {}, the checkpoint needs step {}",
                                         (dir / kFileName).string() + ".part", writer_.end_time() / kStepPeriodNs,
                                         last_step));
  if (sink_) {
    // A late joiner of a restarted base station: the static channels and
    // the maps as the checkpoint holds them, to the stream only.
    if (field) emit_static(*field, bs, false);
    const std::uint64_t t = last_step * kStepPeriodNs;
    sink_->keyframe();
    emit(ch_.fused, t, grid_json(t, bytes(bs.fused_decisions()), 1, kUint8, "target"), false);
    emit(ch_.bound, t, grid_json(t, floats(as_floats(bs.error_bound_map())), 4, kFloat32, "error_bound"), false);
    emit(ch_.perr, t, grid_json(t, floats(as_floats(bs.error_probability_map())), 4, kFloat32, "error_probability"),
         false);
    sink_->step_done(t);
  }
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

std::string RunRecorder::log_json(std::uint64_t t_ns, const std::string& line) {
  return fmt::format(R"({{"timestamp":{},"level":2,"message":"{}","name":"cas","file":"","line":0}})", stamp(t_ns),
                     line);
}

void RunRecorder::log(std::uint64_t t_ns, const std::string& line) { emit(ch_.log, t_ns, log_json(t_ns, line)); }

void RunRecorder::record_step(const StepStatus& st, const BaseStation& bs, bool flush) {
  // What the step's messages need, taken from the base station now; the
  // messages are made here (streamed) or by the worker thread (held).
  Step step{st, bs.last_rows(), bs.records(), bs.mean_error_bound(), bs.mean_empirical_error(), {}, {}, {}, {}, {}};
  // The maps: what changed since the last step (as float32), and the whole
  // maps at step 1, every period_ steps and the last.
  const std::uint32_t k = st.step;
  const auto& fused = bs.fused_decisions();
  const auto& bound_q = bs.error_bound_fixed();
  const auto& perr_q = bs.error_probability_fixed();
  // Only the cells the step can have changed (the base station's lists),
  // each compared with what the recording last gave: the changed ones in
  // cell order.
  // (A cell on both lists is looked at once: seen_ holds the step that
  // last looked at it. Only the changed cells are sorted.)
  std::vector<std::uint32_t> changed;
  for (const auto* list : {&bs.cells_fused_last_step(), &bs.cells_with_new_sums_last_step()})
    for (const Cell c : *list) {
      if (seen_[c] == k) continue;
      seen_[c] = k;
      if (fused[c] != fused_[c] || bound_q[c] != bound_[c] || perr_q[c] != perr_[c]) changed.push_back(c);
    }
  std::sort(changed.begin(), changed.end());
  const std::uint32_t count = static_cast<std::uint32_t>(changed.size());
  step.cells.assign(count * 4, '\0');
  step.fused.assign(count, '\0');
  step.bound.assign(count * 4, '\0');
  step.perr.assign(count * 4, '\0');
  for (std::uint32_t i = 0; i < count; ++i) {
    // The values as error_bound_map() and error_probability_map() give them, as float32.
    const Cell c = changed[i];
    const auto b = static_cast<float>(static_cast<double>(bound_q[c]) / BaseStation::kFixedScale);
    const auto p = static_cast<float>(static_cast<double>(perr_q[c]) / BaseStation::kFixedScale);
    std::memcpy(&step.cells[4 * i], &changed[i], 4);
    step.fused[i] = static_cast<char>(fused[c]);
    std::memcpy(&step.bound[4 * i], &b, 4);
    std::memcpy(&step.perr[4 * i], &p, 4);
    fused_[c] = fused[c], bound_[c] = bound_q[c], perr_[c] = perr_q[c];
  }
  if (k == 1 || k == static_cast<std::uint32_t>(s_.steps) || k % period_ == 0)
    step.whole = {bytes(fused), floats(as_floats(bs.error_bound_map())), floats(as_floats(bs.error_probability_map()))};
  if (released_) throw std::logic_error("RunRecorder::record_step after release()");
  if (defer_ && !worker_.joinable() && worker_wanted_.load()) {
    // From now on a thread of the recorder's own makes the steps kept and
    // those to come (request_worker: a core is free).
    queued_bytes_ = 0;
    worker_ = std::thread([this] { work(); });
  }
  if (defer_ && !worker_.joinable()) {
    // Kept, in order; past the budget, made now (after those kept).
    const std::size_t n = step.rows.size() * sizeof(TrajectoryRow) + step.records.size() * sizeof(RobotRecord) +
                          step.cells.size() + step.fused.size() + step.bound.size() + step.perr.size() +
                          (step.whole ? std::get<0>(*step.whole).size() + std::get<1>(*step.whole).size() +
                                            std::get<2>(*step.whole).size()
                                      : 0);
    if (queued_bytes_ + n <= defer_bytes_) {
      queued_bytes_ += n;
      queue_.push_back(std::move(step));
      return;
    }
    while (write_pending()) {
    }
  }
  if (!worker_.joinable()) {
    write_step(step);
    if (flush) writer_.flush();
    return;
  }
  std::lock_guard<std::mutex> lock(queue_mutex_);
  if (worker_error_) std::rethrow_exception(worker_error_);
  queue_.push_back(std::move(step));
  queue_cv_.notify_one();
}

bool RunRecorder::write_pending() {
  if (!defer_ || released_ || worker_.joinable() || queue_.empty()) return false;
  write_step(queue_.front());
  queue_.pop_front();
  if (queue_.empty()) queued_bytes_ = 0;
  return true;
}

void RunRecorder::request_worker() { worker_wanted_.store(true); }

void RunRecorder::release() {
  if (!defer_ || released_) return;
  released_ = true;
  queued_bytes_ = 0;
  // The steps kept, then the file's end (its summary, the write of a held
  // file), on the worker: request_worker's if it runs, else one started
  // now. finish() joins, then renames; record_step refuses from now on.
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    end_in_worker_ = true;
    done_ = true;
  }
  if (worker_.joinable())
    queue_cv_.notify_one();
  else
    worker_ = std::thread([this] { work(); });
}

void RunRecorder::work() {
  for (;;) {
    Step step;
    bool end = false;  // no step left, and released: the file's end
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      queue_cv_.wait(lock, [&] { return !queue_.empty() || done_; });
      if (queue_.empty() && !end_in_worker_) return;
      if (queue_.empty()) {
        end = true;
      } else {
        step = std::move(queue_.front());
        queue_.pop_front();
      }
    }
    try {
      if (end) {
        if (keep_file_) writer_.finish();
        return;
      }
      write_step(step);
    } catch (...) {
      std::lock_guard<std::mutex> lock(queue_mutex_);
      worker_error_ = std::current_exception();
      queue_.clear();
      return;
    }
  }
}

void RunRecorder::stop_worker() {
  if (!worker_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    done_ = true;
  }
  queue_cv_.notify_one();
  worker_.join();
}

RunRecorder::~RunRecorder() {
  // A held recording (cas_sim, studies) that never finished is only a
  // partial file: it goes. A streamed one (the base station) stays for
  // --resume to continue.
  stop_worker();
  if (held_ && !finished_) {
    std::error_code ec;
    std::filesystem::remove(dir_ / (std::string(kFileName) + ".part"), ec);
  }
}

void RunRecorder::write_step(const Step& step) {
  const StepStatus& st = step.status;
  const std::uint32_t k = st.step;
  const std::uint64_t t = k * kStepPeriodNs;
  const std::uint32_t steps = static_cast<std::uint32_t>(s_.steps);
  const std::uint32_t count = static_cast<std::uint32_t>(step.fused.size());
  emit(ch_.changes, t,
                fmt::format(R"({{"timestamp":{},"step":{},"count":{},"cells":"{}","fused":"{}","error_bound":"{}","error_probability":"{}"}})",
                            stamp(t), k, count, base64(step.cells), base64(step.fused), base64(step.bound),
                            base64(step.perr)));
  if (step.whole) {
    if (sink_) sink_->keyframe();
    emit(ch_.fused, t, grid_json(t, std::get<0>(*step.whole), 1, kUint8, "target"));
    emit(ch_.bound, t, grid_json(t, std::get<1>(*step.whole), 4, kFloat32, "error_bound"));
    emit(ch_.perr, t, grid_json(t, std::get<2>(*step.whole), 4, kFloat32, "error_probability"));
  }
  // The robots: where each sensed and transmitted, connected or not, its
  // sensing disk, and its link to the base station coloured by the power
  // there (red 10 dB below P_TH, yellow at it, green 10 dB above).
  const double pth = s_.channel.noise_db + s_.channel.snr_threshold_db;
  const auto& b = s_.base_station.position_m;
  const double r = s_.sensing.range_m;
  // One compiled format per robot (this is most of a step's recording): the
  // body (a sphere, green if connected, red if not), the sensing disk (a flat
  // cylinder), the link (a line); metadata connected, power_db. No label (the
  // entity's id, robot/<i>, shows on hover): it would add a quarter.
  const std::string disk_size = fmt::format(R"("x":{},"y":{})", 2 * r, 2 * r);
  const std::string base_xy = fmt::format(R"("x":{},"y":{})", b[0], b[1]);
  fmt::memory_buffer out;
  fmt::format_to(fmt::appender(out), R"({{"deletions":[],"entities":[)");
  bool first = true;
  for (const auto& row : step.rows) {
    const double q = std::clamp((row.power_db - pth + 10) / 20, 0.0, 1.0);
    // Each number formatted once (the position is used three times).
    char xy_buf[64];
    const auto xy_end = fmt::format_to(xy_buf, FMT_COMPILE(R"("x":{},"y":{})"), row.x_m, row.y_m);
    const std::string_view xy(xy_buf, static_cast<std::size_t>(xy_end - xy_buf));
    fmt::format_to(
        fmt::appender(out),
        FMT_COMPILE(R"({}{{"timestamp":{{"sec":{},"nsec":0}},"frame_id":"map","id":"robot/{}","lifetime":{{"sec":0,"nsec":0}},"frame_locked":false,)"
        R"("metadata":[{{"key":"connected","value":"{}"}},{{"key":"power_db","value":"{}"}}],"arrows":[],"cubes":[],)"
        R"("spheres":[{{"pose":{{"position":{{{},"z":0.3}},{}}},"size":{{"x":0.6,"y":0.6,"z":0.6}},"color":{}}}],)"
        R"("cylinders":[{{"pose":{{"position":{{{},"z":0.01}},{}}},"size":{{{},"z":0.02}},"bottom_scale":1,"top_scale":1,)"
        R"("color":{{"r":0.3,"g":0.5,"b":1,"a":0.25}}}}],)"
        R"("lines":[{{"type":0,"pose":{{"position":{{"x":0,"y":0,"z":0}},{}}},"thickness":0.08,"scale_invariant":false,)"
        R"("points":[{{{},"z":0.3}},{{{},"z":0.4}}],"color":{{"r":{:.3f},"g":{:.3f},"b":0,"a":{}}},"colors":[],"indices":[]}}],)"
        R"("triangles":[],"texts":[],"models":[]}})"),
        first ? "" : ",", t / 1'000'000'000, row.robot, row.connected ? 1 : 0, row.power_db, xy, kIdentity,
        row.connected ? R"({"r":0.1,"g":0.75,"b":0.2,"a":1})" : R"({"r":0.9,"g":0.2,"b":0.1,"a":1})", xy, kIdentity,
        disk_size, kIdentity, xy, base_xy, std::min(1.0, 2 * (1 - q)), std::min(1.0, 2 * q),
        row.connected ? "1" : "0.35");
    first = false;
  }
  fmt::format_to(fmt::appender(out), "]}}");
  emit(ch_.robots, t, std::string_view(out.data(), out.size()));
  emit(ch_.metrics, t,
                fmt::format(R"({{"step":{},"error_bound":{},"empirical_error":{},"robots_connected":{},)"
                            R"("error_probability":{},"error_probability_halfwidth":{}}})",
                            k, num(st.error_bound), num(st.empirical_error), st.robots_connected,
                            num(st.error_probability), num(st.error_probability_halfwidth)));
  log(t, fmt::format("step {}: bound {:.5f}, error {:.5f}, {} of {} connected", k, st.error_bound, st.empirical_error,
                     st.robots_connected, step.records.size()));
  for (std::size_t i = 0; i < step.records.size(); ++i) {
    const auto& rec = step.records[i];
    if (rec.first_connected_step && *rec.first_connected_step == k)
      log(t, fmt::format("robot {} connected for the first time", i));
    if (rec.lost_at_step && *rec.lost_at_step == k) log(t, fmt::format("robot {} lost", i));
  }
  if (k == steps)
    log(t, fmt::format("last step: time-averaged bound {:.5f}, time-averaged error {:.5f}", step.mean_bound,
                       step.mean_error));
  writer_.close_chunk();
  if (sink_) sink_->step_done(t);
}

void RunRecorder::finish() {
  stop_worker();  // it makes every step queued before it stops (released: and the file's end)
  if (worker_error_) std::rethrow_exception(worker_error_);
  while (write_pending()) {
  }
  const auto part = dir_ / (std::string(kFileName) + ".part");
  std::error_code ec;
  if (!keep_file_) {  // streamed only
    std::filesystem::remove(part, ec);
    finished_ = true;
    return;
  }
  writer_.finish();
  std::filesystem::rename(part, dir_ / kFileName, ec);
  if (ec) throw std::runtime_error("cannot rename " + part.string() + ": " + ec.message());
  finished_ = true;
}

void RunRecorder::discard() {
  stop_worker();
  std::error_code ec;
  std::filesystem::remove(dir_ / (std::string(kFileName) + ".part"), ec);
}

}  // namespace cas
