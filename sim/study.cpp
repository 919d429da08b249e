#include "study.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <mutex>
#include <optional>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "cas/atomic_file.hpp"
#include "cas/run_id.hpp"
#include "cas/version.hpp"
#include "results_writer.hpp"
#include "run_recorder.hpp"
#include "simulation.hpp"

namespace cas {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kManifestFormat = 1;

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A swept value as it appears in a folder label: no spaces after the commas
// of a list, no '/'.
std::string label_value(std::string v) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (v[i] == ' ' && i > 0 && v[i - 1] == ',') continue;
    out += v[i] == '/' ? '_' : v[i];
  }
  return out;
}

// "--set KEY" in a loader message about a swept key reads "--sweep KEY".
std::string sweep_message(std::string msg, const std::vector<SweepAxis>& axes) {
  for (const auto& a : axes) {
    const std::string from = "--set " + a.key;
    for (std::size_t p = 0; (p = msg.find(from, p)) != std::string::npos; p += from.size())
      msg.replace(p, 5, "--sweep");
  }
  return msg;
}

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

json definition(const StudySpec& spec) {
  json sweep = json::array();
  for (const auto& a : spec.axes) sweep.push_back({{"key", a.key}, {"values", a.values}});
  return {{"format", kManifestFormat}, {"scenario_yaml", resolved_yaml(spec.base)}, {"strategies", spec.strategies},
          {"sweep", sweep}, {"runs", spec.runs}};
}

}  // namespace

SweepAxis parse_sweep(const std::string& spec) {
  const auto eq = spec.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == spec.size())
    throw ConfigError("--sweep " + spec + ": expected KEY=V1,V2,... with a dotted key, e.g. channel.snr_threshold_db=16,22");
  SweepAxis a;
  a.key = spec.substr(0, eq);
  if (a.key == "seed")
    throw ConfigError("--sweep " + spec + ": the seeds are --seed (the first) and --runs (how many), the same at every point");
  if (a.key == "planner.strategy")
    throw ConfigError("--sweep " + spec + ": strategies are swept by --strategy a,b,...");
  if (a.key == "name") throw ConfigError("--sweep " + spec + ": 'name' names the study, it is not swept");
  a.values = parse_sweep_values(a.key, spec.substr(eq + 1));
  return a;
}

Shard parse_shard(const std::string& spec) {
  const auto slash = spec.find('/');
  const auto count = slash == std::string::npos ? std::nullopt : parse_unsigned(spec.substr(slash + 1));
  if (!count || *count < 1 || *count > 1000000)
    throw ConfigError("--shard " + spec + ": expected I/K (0 <= I < K) or auto/K, e.g. 0/4");
  std::string index_text = spec.substr(0, slash);
  if (index_text == "auto") {
    const char* slurm = std::getenv("SLURM_ARRAY_TASK_ID");
    const char* k8s = std::getenv("JOB_COMPLETION_INDEX");
    if (slurm && *slurm) {
      index_text = slurm;
    } else if (k8s && *k8s) {
      index_text = k8s;
    } else {
      throw ConfigError("--shard " + spec + ": auto needs SLURM_ARRAY_TASK_ID (a Slurm array job) or "
                        "JOB_COMPLETION_INDEX (a Kubernetes Indexed Job)");
    }
  }
  const auto index = parse_unsigned(index_text);
  if (!index || *index >= *count)
    throw ConfigError("--shard " + spec + ": the index " + index_text + " must be in 0.." + std::to_string(*count - 1) +
                      (spec.rfind("auto", 0) == 0 ? " (submit the array as --array=0-" + std::to_string(*count - 1) + ")" : ""));
  return {static_cast<int>(*index), static_cast<int>(*count)};
}

Study::Study(StudySpec spec) : spec_(std::move(spec)) { resolve(); }

void Study::resolve() {
  if (spec_.runs < 1) throw ConfigError("--runs must be at least 1");
  if (spec_.strategies.empty()) spec_.strategies = {spec_.base.planner.strategy};
  std::set<std::string> keys;
  for (const auto& a : spec_.axes)
    if (!keys.insert(a.key).second) throw ConfigError("--sweep " + a.key + ": the key is swept twice");
  std::vector<StrategyVariant> variants;
  for (const auto& st : spec_.strategies) variants.push_back(parse_variant(st));
  // Every point: the cartesian product, the first axis outermost.
  std::size_t points = 1;
  for (const auto& a : spec_.axes) points *= a.values.size();
  std::set<std::string> labels;
  const std::string base_yaml = resolved_yaml(spec_.base);
  for (std::size_t p = 0; p < points; ++p) {
    std::vector<std::string> values(spec_.axes.size()), overrides;
    std::string suffix, where;
    for (std::size_t i = spec_.axes.size(), rest = p; i-- > 0;) {
      const auto& a = spec_.axes[i];
      values[i] = a.values[rest % a.values.size()];
      rest /= a.values.size();
    }
    for (std::size_t i = 0; i < spec_.axes.size(); ++i) {
      overrides.push_back(spec_.axes[i].key + "=" + values[i]);
      suffix += "@" + spec_.axes[i].key + "=" + label_value(values[i]);
      where += (i ? " " : "") + std::string("--sweep ") + spec_.axes[i].key + "=" + values[i];
    }
    Scenario point = spec_.base;
    if (!overrides.empty()) {
      try {
        point = parse_scenario(base_yaml, where, overrides, spec_.limits);
      } catch (const ConfigError& e) {
        throw ConfigError(where + ": " + sweep_message(e.what(), spec_.axes));
      }
    }
    for (std::size_t v = 0; v < variants.size(); ++v) {
      StudyCell c;
      c.strategy = spec_.strategies[v];
      c.label = c.strategy + suffix;
      c.values = values;
      try {
        c.scenario = apply_variant(point, variants[v]);
      } catch (const ConfigError& e) {
        throw ConfigError((where.empty() ? "" : where + ": ") + "--strategy " + c.strategy + ": " +
                          sweep_message(e.what(), spec_.axes));
      }
      if (!labels.insert(c.label).second)
        throw ConfigError("--sweep/--strategy: two points are both labelled '" + c.label + "'");
      cells_.push_back(std::move(c));
    }
  }
  for (const auto& c : cells_) {
    const std::string y = resolved_yaml(c.scenario);
    const std::string key = "\nseed: ";  // to_yaml writes the seed first, after the name
    const std::size_t at = y.find(key), end = at == std::string::npos ? at : y.find('\n', at + key.size());
    if (end == std::string::npos) throw std::logic_error("resolved_yaml without a seed line");
    yaml_around_seed_.emplace_back(y.substr(0, at + key.size()), y.substr(end));
  }
  const json def = definition(spec_);
  hash_ = hex64(fnv1a64(def.dump()));
  std::string cmd = "cas_sim --scenario " + spec_.base.name;
  for (const auto& o : spec_.overrides) {
    if (o.rfind("seed=", 0) == 0) {
      cmd += " --seed " + o.substr(5);
    } else if (o.rfind("steps=", 0) == 0) {
      cmd += " --steps " + o.substr(6);
    } else {
      cmd += " --set " + o;
    }
  }
  cmd += " --runs " + std::to_string(spec_.runs) + " --strategy " + join(spec_.strategies, ",");
  for (const auto& a : spec_.axes) cmd += " --sweep '" + a.key + "=[" + join(a.values, ", ") + "]'";
  command_ = cmd;
}

Study Study::from_manifest(const std::string& json_text, const std::string& origin) {
  json j;
  try {
    j = json::parse(json_text);
  } catch (const json::exception& e) {
    throw ConfigError(origin + ": not a study manifest (" + std::string(e.what()) + ")");
  }
  try {
    if (!j.is_object() || j.value("format", 0) != kManifestFormat)
      throw ConfigError(origin + ": not a study manifest of format " + std::to_string(kManifestFormat));
    StudySpec spec;
    spec.limits = ResourceLimits::large();  // it ran: do not refuse it now
    spec.base = parse_scenario(j.at("scenario_yaml").get<std::string>(), origin + " (scenario_yaml)",
                               std::vector<std::string>{}, spec.limits);
    spec.strategies = j.at("strategies").get<std::vector<std::string>>();
    for (const auto& a : j.at("sweep")) spec.axes.push_back({a.at("key").get<std::string>(), a.at("values").get<std::vector<std::string>>()});
    spec.runs = j.at("runs").get<int>();
    if (j.contains("overrides")) spec.overrides = j["overrides"].get<std::vector<std::string>>();
    Study s(std::move(spec));
    if (j.contains("study_hash") && j["study_hash"] != s.hash())
      throw ConfigError(origin + ": study_hash " + j["study_hash"].get<std::string>() + " does not match its definition (" +
                        s.hash() + "): the file was edited");
    return s;
  } catch (const json::exception& e) {
    throw ConfigError(origin + ": malformed study manifest: " + std::string(e.what()));
  }
}

std::uint64_t Study::seed_of(std::size_t task) const {
  return spec_.base.seed + static_cast<std::uint64_t>(task % static_cast<std::size_t>(spec_.runs));
}

Scenario Study::scenario_of(std::size_t task) const {
  Scenario s = cell_of(task).scenario;
  s.seed = seed_of(task);
  return s;
}

fs::path Study::run_dir(std::size_t task) const {
  return fs::path("runs") / cell_of(task).label / fmt::format("seed-{}", seed_of(task));
}

std::string Study::run_hash(std::size_t task) const {
  const auto& [before, after] = yaml_around_seed_[task / static_cast<std::size_t>(spec_.runs)];
  return hex64(fnv1a64(after, fnv1a64(std::to_string(seed_of(task)), fnv1a64(before))));
}

std::vector<std::size_t> Study::shard_tasks(const Shard& shard) const {
  std::vector<std::size_t> out;
  for (std::size_t t = static_cast<std::size_t>(shard.index); t < tasks(); t += static_cast<std::size_t>(shard.count))
    out.push_back(t);
  return out;
}

std::string Study::manifest_json() const {
  json j = definition(spec_);
  j["study_hash"] = hash_;
  j["command"] = command_;
  j["overrides"] = spec_.overrides;
  return j.dump(2) + "\n";
}

std::string Study::command() const { return command_; }

std::string Study::difference(const Study& o) const {
  if (o.hash_ == hash_) return "";
  const std::string a = resolved_yaml(o.spec_.base), b = resolved_yaml(spec_.base);
  if (a != b) {
    std::istringstream sa(a), sb(b);
    std::string la, lb;
    for (int line = 1;; ++line) {
      const bool ea = !std::getline(sa, la), eb = !std::getline(sb, lb);
      if (ea || eb || la != lb)
        return fmt::format("the scenario differs at line {} of scenario.yaml: '{}' there, '{}' here", line,
                           ea ? "" : la, eb ? "" : lb);
    }
  }
  if (o.spec_.strategies != spec_.strategies)
    return "strategies: " + join(o.spec_.strategies, ",") + " there, " + join(spec_.strategies, ",") + " here";
  if (o.spec_.runs != spec_.runs)
    return fmt::format("runs: {} there, {} here", o.spec_.runs, spec_.runs);
  auto axes = [](const std::vector<SweepAxis>& v) {
    std::string s;
    for (const auto& a : v) s += (s.empty() ? "" : " ") + a.key + "=[" + join(a.values, ", ") + "]";
    return s.empty() ? std::string("no sweep") : s;
  };
  return "sweep: " + axes(o.spec_.axes) + " there, " + axes(spec_.axes) + " here";
}

const std::vector<std::string>& run_metric_columns() {
  static const std::vector<std::string> cols = {
      "steps", "robots", "final_error_bound", "final_empirical_error", "time_averaged_error_bound",
      "time_averaged_empirical_error", "connected_fraction", "connected_after_first_fraction", "lost_robots",
      "rejected_messages", "late_messages", "power_threshold_db", "wall_seconds"};
  return cols;
}

namespace {

std::vector<std::string> metric_fields(const json& summary) {
  std::vector<std::string> out;
  for (const auto& c : run_metric_columns()) {
    const auto it = summary.find(c);
    out.push_back(it == summary.end() || it->is_null() ? std::string() : csv_field(it->dump()));
  }
  return out;
}

}  // namespace

std::vector<std::string> run_metric_fields(const std::string& summary_json) {
  return metric_fields(json::parse(summary_json));
}

std::string runs_csv(const std::vector<std::string>& keys, const std::vector<RunRow>& rows) {
  std::string text = "label,strategy";
  for (const auto& k : keys) text += "," + csv_field(k);
  text += ",seed";
  for (const auto& c : run_metric_columns()) text += "," + c;
  text += "\n";
  for (const auto& r : rows) {
    text += csv_field(r.label) + "," + csv_field(r.strategy);
    for (const auto& v : r.values) text += "," + csv_field(v);
    text += "," + std::to_string(r.seed);
    for (const auto& m : r.metrics) text += "," + m;
    text += "\n";
  }
  return text;
}

void simulate_run(const Scenario& s, const PlannerFactory& planners, SimulatedRun& run,
                  const std::function<void(Simulation&, const StepStatus&)>& after_step,
                  const std::function<void(Simulation&)>& before_first_step) {
  const auto t0 = std::chrono::steady_clock::now();  // the run's own time (wall_seconds) from here
  run.sim = std::make_unique<Simulation>(s, planners);
  if (before_first_step) before_first_step(*run.sim);
  for (int k = 1; k <= s.steps; ++k) {
    run.last = run.sim->step();
    if (after_step) after_step(*run.sim, run.last);
  }
  run.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::vector<std::exception_ptr> run_parallel(std::size_t count, int jobs, const std::function<void(std::size_t)>& body,
                                             const std::function<void(std::size_t)>& finished,
                                             const std::function<void()>& poll) {
  std::vector<std::exception_ptr> errors(count);
  std::atomic<std::size_t> next{0};
  std::mutex mu;
  std::condition_variable cv;
  int returned = 0;
  auto worker = [&] {
    for (;;) {
      const std::size_t i = next.fetch_add(1);
      if (i >= count) break;
      try {
        body(i);
      } catch (...) {
        errors[i] = std::current_exception();
      }
      if (finished) {
        std::lock_guard<std::mutex> lock(mu);
        finished(i);
      }
    }
    std::lock_guard<std::mutex> lock(mu);
    ++returned;
    cv.notify_all();
  };
  const int threads = static_cast<int>(std::min<std::size_t>(std::max(1, jobs), std::max<std::size_t>(1, count)));
  std::vector<std::thread> pool;
  for (int j = 0; j < threads; ++j) pool.emplace_back(worker);
  if (poll)
    for (;;) {
      std::unique_lock<std::mutex> lock(mu);
      if (cv.wait_for(lock, std::chrono::milliseconds(50), [&] { return returned == threads; })) break;
      lock.unlock();
      poll();
    }
  for (auto& t : pool) t.join();
  return errors;
}

std::optional<RunRecord> read_complete_run(const fs::path& dir, const std::string& scenario_hash) {
  std::error_code ec;
  if (!fs::is_regular_file(dir / "summary.json", ec) || !fs::is_regular_file(dir / "metrics.csv", ec) ||
      !fs::is_regular_file(dir / "trajectories.csv", ec))
    return std::nullopt;
  // scenario.yaml is written without fsync (Durability::kProcessCrash): a
  // power loss may have lost it, which its hash tells.
  if (hex64(fnv1a64(read_text(dir / "scenario.yaml"))) != scenario_hash) return std::nullopt;
  json j;
  try {
    j = json::parse(read_text(dir / "summary.json"));
    if (!j.is_object() || j.value("scenario_hash", std::string()) != scenario_hash) return std::nullopt;
    RunRecord r;
    auto& s = r.summary;
    s.strategy = j.at("strategy").get<std::string>();
    s.seed = j.at("seed").get<std::uint64_t>();
    s.final_error_bound = j.at("final_error_bound").get<double>();
    s.final_empirical_error = j.at("final_empirical_error").get<double>();
    s.time_averaged_error_bound = j.at("time_averaged_error_bound").get<double>();
    s.time_averaged_empirical_error = j.at("time_averaged_empirical_error").get<double>();
    s.connected_fraction = j.at("connected_fraction").get<double>();
    s.wall_seconds = j.at("wall_seconds").get<double>();
    r.metrics = metric_fields(j);
    return r;
  } catch (const json::exception&) {
    return std::nullopt;  // torn or foreign: run it again
  }
}

void prepare_study_folder(const Study& study, const fs::path& out) {
  const fs::path manifest = out / "study.json";
  std::error_code ec;
  if (fs::exists(manifest, ec)) {
    const Study there = Study::from_manifest(read_text(manifest), manifest.string());
    const std::string diff = study.difference(there);
    if (!diff.empty())
      throw ConfigError("--out " + out.string() + " holds another study (" + diff +
                        "): give another --out, or remove the folder to start again");
    if (!fs::exists(out / "scenario.yaml", ec)) write_file_atomically(out / "scenario.yaml", resolved_yaml(study.spec().base));
    return;
  }
  fs::create_directories(out, ec);
  if (ec) throw ConfigError("--out " + out.string() + ": cannot create the folder: " + ec.message());
  write_file_atomically(out / "scenario.yaml", resolved_yaml(study.spec().base));
  write_file_atomically(manifest, study.manifest_json());
}

std::vector<std::size_t> missing_tasks(const Study& study, const fs::path& out, const Shard& shard) {
  std::vector<std::size_t> todo;
  for (const auto t : study.shard_tasks(shard))
    if (!read_complete_run(out / study.run_dir(t), study.run_hash(t))) todo.push_back(t);
  return todo;
}

StudyOutcome run_study(const Study& study, const fs::path& out, const StudyOptions& options) {
  if (options.shard.count > 1) {  // which shard the folder holds, for merge's messages
    fs::create_directories(out / "shards");
    write_file_atomically(out / "shards" / fmt::format("{}-of-{}", options.shard.index, options.shard.count), "",
                          Durability::kProcessCrash);
  }
  const std::vector<std::size_t> todo = missing_tasks(study, out, options.shard);
  StudyOutcome outcome;
  outcome.ran = todo.size();
  outcome.skipped = study.shard_tasks(options.shard).size() - todo.size();
  StudyProgress progress{0, todo.size()};
  const auto errors = run_parallel(
      todo.size(), options.jobs,
      [&](std::size_t i) {
        const Scenario s = study.scenario_of(todo[i]);
        ResultsWriter w(out / study.run_dir(todo[i]), false);
        w.write_scenario(s, options.argv, Durability::kProcessCrash);  // checked by read_complete_run
        SimulatedRun r;
        std::optional<RunRecorder> recorder;
        simulate_run(
            s, {}, r,
            [&](Simulation& sim, const StepStatus& st) {
              w.write_step(st, sim.base_station().last_rows());
              if (recorder) recorder->record_step(st, sim.base_station());
              if (options.step_hook) options.step_hook(i, static_cast<int>(st.step));
            },
            [&](Simulation& sim) {
              if (options.record)
                recorder.emplace(out / study.run_dir(todo[i]), s, sim.emulator().field(), sim.base_station(), false);
            });
        if (recorder) recorder->finish();
        w.write_summary(s, r.sim->base_station(), r.wall_seconds);
      },
      [&](std::size_t) {
        ++progress.done;
        if (options.progress) options.progress(progress);
      });
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  return outcome;
}

std::vector<RunRecord> collect_runs(const Study& study, const std::vector<fs::path>& dirs) {
  std::vector<std::optional<RunRecord>> found(study.tasks());
  std::vector<int> where(study.tasks(), -1);
  std::vector<std::string> duplicated;
  std::vector<std::size_t> per_dir(dirs.size(), 0);
  for (std::size_t t = 0; t < study.tasks(); ++t) {
    const std::string hash = study.run_hash(t);
    for (std::size_t d = 0; d < dirs.size(); ++d) {
      auto r = read_complete_run(dirs[d] / study.run_dir(t), hash);
      if (!r) continue;
      ++per_dir[d];
      if (found[t]) {
        duplicated.push_back(fmt::format("{} (in {} and {})", study.run_dir(t).string(), dirs[where[t]].string(),
                                         dirs[d].string()));
        continue;
      }
      r->task = t;
      r->dir = dirs[d] / study.run_dir(t);
      r->summary.strategy = study.cell_of(t).strategy;
      found[t] = std::move(r);
      where[t] = static_cast<int>(d);
    }
  }
  auto listing = [](const std::vector<std::string>& v) {
    std::string s;
    for (std::size_t i = 0; i < v.size() && i < 8; ++i) s += (i ? ", " : "") + v[i];
    if (v.size() > 8) s += fmt::format(", ... ({} in all)", v.size());
    return s;
  };
  if (!duplicated.empty())
    throw ConfigError(fmt::format("{} run{} found twice: {}", duplicated.size(), duplicated.size() > 1 ? "s" : "",
                                  listing(duplicated)));
  std::vector<std::string> missing;
  for (std::size_t t = 0; t < study.tasks(); ++t)
    if (!found[t]) missing.push_back(study.run_dir(t).string());
  if (!missing.empty()) {
    std::string empty;
    for (std::size_t d = 0; d < dirs.size(); ++d)
      if (per_dir[d] == 0) empty += (empty.empty() ? "" : ", ") + dirs[d].string();
    // The shards the folders say they ran (shards/<I>-of-<K>), to name the
    // missing ones.
    std::set<std::pair<int, int>> given;
    std::error_code ec;
    for (const auto& d : dirs)
      for (fs::directory_iterator it(d / "shards", ec), end; !ec && it != end; it.increment(ec)) {
        int i = 0, k = 0;
        if (std::sscanf(it->path().filename().c_str(), "%d-of-%d", &i, &k) == 2) given.insert({i, k});
      }
    std::string shards;
    if (!given.empty() && std::all_of(given.begin(), given.end(), [&](auto& g) { return g.second == given.begin()->second; })) {
      const int k = given.begin()->second;
      std::set<int> short_of;
      for (std::size_t t = 0; t < study.tasks(); ++t)
        if (!found[t]) short_of.insert(static_cast<int>(t % static_cast<std::size_t>(k)));
      for (const int i : short_of)
        shards += fmt::format("{}shard {}/{} {}", shards.empty() ? "; " : ", ", i, k,
                              given.count({i, k}) ? "incomplete (run it again: it resumes)" : "not given");
    }
    throw ConfigError(fmt::format("{} of {} runs missing (not in any folder given, or not complete): {}{}{}",
                                  missing.size(), study.tasks(), listing(missing), shards,
                                  empty.empty() ? "" : "; no complete run in " + empty));
  }
  std::vector<RunRecord> out;
  out.reserve(found.size());
  for (auto& r : found) out.push_back(std::move(*r));
  return out;
}

void write_study_tables(const Study& study, const std::vector<RunRecord>& records, const fs::path& out) {
  std::vector<std::string> keys;
  for (const auto& a : study.spec().axes) keys.push_back(a.key);
  // runs.csv: one row per run, in the study's order.
  std::vector<RunRow> runs;
  std::vector<RunSummary> by_cell;
  for (const auto& r : records) {
    const StudyCell& c = study.cell_of(r.task);
    runs.push_back({c.label, c.strategy, c.values, r.summary.seed, r.metrics});
    RunSummary s = r.summary;
    s.strategy = c.label;  // grouped by cell
    by_cell.push_back(s);
  }
  std::vector<StrategyAggregate> rows = aggregate(by_cell);
  std::vector<std::vector<std::string>> values;
  for (auto& row : rows) {
    const auto it = std::find_if(study.cells().begin(), study.cells().end(),
                                 [&](const StudyCell& c) { return c.label == row.strategy; });
    row.strategy = it->strategy;
    values.push_back(it->values);
  }
  write_file_atomically(out / "runs.csv", runs_csv(keys, runs));
  write_file_atomically(out / "aggregate.csv", aggregate_csv(rows, keys, values));
  write_file_atomically(out / "aggregate.md", aggregate_markdown(rows, keys, values));
}

std::string montecarlo_json(const Study& study, double wall_seconds, int jobs, const std::vector<std::string>& argv) {
  const auto& b = study.spec().base;
  json sweep = json::array();
  for (const auto& a : study.spec().axes) sweep.push_back({{"key", a.key}, {"values", a.values}});
  json j;
  j["scenario"] = b.name;
  j["first_seed"] = b.seed;
  j["runs_per_strategy"] = study.spec().runs;
  j["steps"] = b.steps;
  j["jobs"] = jobs;
  j["wall_seconds"] = wall_seconds;
  j["command"] = study.command();
  j["argv"] = argv;
  j["version"] = version();
  j["scenario_hash"] = scenario_hash(b);
  j["study_hash"] = study.hash();
  j["strategies"] = study.spec().strategies;
  j["sweep"] = sweep;
  j["runs"] = study.tasks();
  return j.dump(2) + "\n";
}

Study merge_shards(const std::vector<fs::path>& shards, const fs::path& out, std::vector<RunRecord>* merged) {
  if (shards.empty()) throw ConfigError("merge: no shard folders given");
  std::optional<Study> study;
  for (const auto& d : shards) {
    const fs::path manifest = d / "study.json";
    std::error_code ec;
    if (!fs::is_regular_file(manifest, ec))
      throw ConfigError("merge: " + d.string() + " is not a study folder (no study.json)");
    Study s = Study::from_manifest(read_text(manifest), manifest.string());
    if (!study) {
      study = std::move(s);
    } else if (const std::string diff = study->difference(s); !diff.empty()) {
      throw ConfigError("merge: " + d.string() + " is of another study than " + shards[0].string() + " (" + diff + ")");
    }
  }
  const std::vector<RunRecord> records = collect_runs(*study, shards);
  prepare_study_folder(*study, out);
  // The run folders, linked (copied across file systems) into `out`.
  std::error_code ec;
  for (const auto& r : records) {
    const fs::path dst = out / study->run_dir(r.task);
    if (fs::weakly_canonical(r.dir, ec) == fs::weakly_canonical(dst, ec)) continue;  // merged into a shard's folder
    fs::create_directories(dst);
    for (const auto& f : fs::directory_iterator(r.dir)) {
      if (!f.is_regular_file()) continue;
      const fs::path target = dst / f.path().filename();
      fs::remove(target, ec);
      fs::create_hard_link(f.path(), target, ec);
      if (ec) fs::copy_file(f.path(), target, fs::copy_options::overwrite_existing);
    }
  }
  if (merged) *merged = records;
  return std::move(*study);
}

}  // namespace cas
