// _cas: the Python bindings of the simulator (the compiled half of the `cas`
// package; python/cas/ is the half users import). Scenarios, runs, stepping,
// planners written in Python and Monte Carlo studies. The math stays in the
// C++ core: this file only converts (STYLE.md 2, one conversion point).
//
// The GIL: released while C++ runs (a run, a step, a study, a channel fit);
// taken back briefly between steps to let Ctrl-C through
// (PyErr_CheckSignals) and for each call of a Python planner.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "callback_planner.hpp"
#include "cas/config.hpp"
#include "cas/grid.hpp"
#include "cas/atomic_file.hpp"
#include "cas/detection.hpp"
#include "cas/channel.hpp"
#include "cas/run_id.hpp"
#include "cas/version.hpp"
#include "montecarlo.hpp"
#include "results_writer.hpp"
#include "simulation.hpp"
#include "study.hpp"

namespace py = pybind11;

void bind_channel(py::module_& m);  // channel.cpp

namespace {

using Clock = std::chrono::steady_clock;

// ---------------------------------------------------------------- scenarios

// The scenario's fields as nested Python dicts and lists, by the same visit()
// that reads and writes its YAML (config.hpp).
template <class T>
struct is_vector : std::false_type {};
template <class T>
struct is_vector<std::vector<T>> : std::true_type {};

struct DictArchive {
  py::dict d;
  template <class T>
  void operator()(const char* key, T& v) {
    d[key] = convert(v);
  }
  template <class T>
  static py::object convert(T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      return py::bool_(v);
    } else if constexpr (std::is_arithmetic_v<T>) {
      return py::cast(v);
    } else if constexpr (std::is_same_v<T, std::string>) {
      return py::str(v);
    } else if constexpr (std::is_same_v<T, cas::Point2>) {
      return py::list(py::make_tuple(v[0], v[1]));
    } else if constexpr (is_vector<T>::value) {
      py::list l;
      for (auto& x : v) l.append(convert(x));
      return std::move(l);
    } else {
      DictArchive sub;
      v.visit(sub);
      return std::move(sub.d);
    }
  }
};

py::dict scenario_dict(const cas::Scenario& s) {
  DictArchive a;
  cas::Scenario copy = s;
  copy.visit(a);
  return a.d;
}

cas::ResourceLimits limits_of(bool allow_large) {
  return allow_large ? cas::ResourceLimits::large() : cas::ResourceLimits{};
}

// ---------------------------------------------------------------- runs

// Raised by the planner callback after it stored the Python exception: it
// unwinds the C++ step, and the binding raises the stored error.
struct PlannerAborted {};

// A run: the simulation, what it produced so far, and a Python planner's
// error. Shared by the Python Simulation, its Result and its arrays' bases.
struct RunState {
  cas::Scenario scenario;
  std::unique_ptr<cas::Simulation> sim;
  std::vector<cas::StepStatus> steps;
  std::vector<std::vector<cas::TrajectoryRow>> rows;  // per step
  double wall_seconds = 0;  // construction and steps, as cas_sim times them
  std::string planner_label;  // "" with a built-in strategy
  // The Python planner's failure (set with the GIL held).
  std::optional<py::error_already_set> planner_error;
  std::uint32_t error_robot = 0, error_step = 0;
  std::string error_text;
  bool failed = false;  // a step was cut short: the state is not a step's end
  // Set while a thread steps it (the GIL released): the others may not step
  // it or read what a step changes (checked with the GIL held).
  bool busy = false;
};

// What reads a run's state refuses while another thread steps it.
const RunState& idle(const RunState& st) {
  if (st.busy) throw std::runtime_error("the simulation is in the middle of a step (in another thread, or its planner is running)");
  return st;
}

PyObject* planner_error_type = nullptr;  // _cas.PlannerError (made in PYBIND11_MODULE, never freed)

// What the planner function sees of one planning step: copies of the
// candidates' numbers (small) and a read-only view of the robot's map.
struct PlannerView {
  std::uint32_t robot = 0, step = 0, steps_total = 0;
  double cell_m = 0;
  int nx = 0, ny = 0;
  cas::Point2 position_m{};
  int cell_ix = 0, cell_iy = 0;
  std::vector<double> cand_xy;  // n x 2
  std::vector<int> cand_cell;   // n x 2: ix, iy
  std::vector<double> mean_db, std_db, log_connect, sensing;
  double backlog = 0, power_threshold_db = 0;
  const std::vector<double>* information = nullptr;  // lives as long as `owner`
  std::shared_ptr<RunState> owner;
};

py::array_t<double> vec_array(const std::vector<double>& v) { return py::array_t<double>(v.size(), v.data()); }

py::object readonly(py::array a) {
  a.attr("flags").attr("writeable") = false;
  return std::move(a);
}

// A no-copy, read-only [row = iy, column = ix] view of a per-cell vector that
// lives as long as `owner`.
template <class T>
py::object grid_view(const std::vector<T>& v, int nx, int ny, const std::shared_ptr<RunState>& owner) {
  auto* keep = new std::shared_ptr<RunState>(owner);
  py::capsule base(keep, [](void* p) { delete static_cast<std::shared_ptr<RunState>*>(p); });
  py::array_t<T> a({ny, nx}, {static_cast<py::ssize_t>(nx * sizeof(T)), static_cast<py::ssize_t>(sizeof(T))},
                   v.data(), base);
  return readonly(a);
}

template <class T>
py::object grid_copy(const std::vector<T>& v, int nx, int ny) {
  py::array_t<T> a({ny, nx});
  std::copy(v.begin(), v.end(), a.mutable_data());
  return std::move(a);
}

// "TypeName: message" of a Python exception (the GIL held).
std::string exception_text(const py::error_already_set& e) {
  const std::string type = py::str(e.type().attr("__name__"));
  const std::string msg = py::str(e.value());
  return msg.empty() ? type : type + ": " + msg;
}

cas::PlannerFactory python_planner(std::shared_ptr<py::object> fn, std::weak_ptr<RunState> weak) {
  return [fn, weak](const cas::Scenario& s, const cas::Grid& grid, std::uint32_t) -> std::unique_ptr<cas::Planner> {
    const double p_th = cas::LinkModel(s.channel).power_threshold_db();
    return cas::make_callback_planner([fn, weak, grid, p_th](const cas::CandidateView& v) -> std::size_t {
      auto state = weak.lock();
      PlannerView pv;
      pv.robot = v.robot, pv.step = v.step, pv.steps_total = v.steps_total;
      pv.cell_m = grid.cell_m(), pv.nx = grid.nx(), pv.ny = grid.ny();
      pv.position_m = grid.centre(v.current);
      pv.cell_ix = grid.ix(v.current), pv.cell_iy = grid.iy(v.current);
      const std::size_t n = v.candidates->size();
      pv.cand_xy.resize(2 * n);
      pv.cand_cell.resize(2 * n);
      for (std::size_t i = 0; i < n; ++i) {
        const cas::Cell c = (*v.candidates)[i];
        const auto p = grid.centre(c);
        pv.cand_xy[2 * i] = p[0], pv.cand_xy[2 * i + 1] = p[1];
        pv.cand_cell[2 * i] = grid.ix(c), pv.cand_cell[2 * i + 1] = grid.iy(c);
      }
      pv.mean_db = *v.mean_db, pv.std_db = *v.std_db, pv.log_connect = *v.log_connect, pv.sensing = *v.sensing;
      pv.backlog = v.backlog;
      pv.power_threshold_db = p_th;
      pv.information = v.information;
      pv.owner = state;
      py::gil_scoped_acquire gil;
      try {
        py::object r = (*fn)(py::cast(std::move(pv)));
        PyObject* idx = PyNumber_Index(r.ptr());
        if (!idx) {
          PyErr_Clear();
          throw py::type_error("the planner returned " + py::repr(r).cast<std::string>() +
                               ", not an index into view.candidates_m");
        }
        const long long k = py::reinterpret_steal<py::int_>(idx).cast<long long>();
        if (k < 0 || static_cast<std::size_t>(k) >= n)
          throw cas::PlannerChoiceError("robot " + std::to_string(v.robot) + ", step " + std::to_string(v.step) +
                                        ": the planner chose candidate " + std::to_string(k) + " of " +
                                        std::to_string(n) + " (0.." + std::to_string(n - 1) + ")");
        return static_cast<std::size_t>(k);
      } catch (py::error_already_set& e) {
        if (state) {
          state->error_robot = v.robot, state->error_step = v.step;
          state->error_text = exception_text(e);
          state->planner_error.emplace(e);
        }
        throw PlannerAborted{};
      } catch (py::builtin_exception& e) {
        if (state) {
          state->error_robot = v.robot, state->error_step = v.step;
          e.set_error();
          py::error_already_set err;
          state->error_text = exception_text(err);
          state->planner_error.emplace(err);
        }
        throw PlannerAborted{};
      }
    });
  };
}

// Raises the planner's stored error: KeyboardInterrupt as it is, anything else
// as cas.PlannerError naming the robot and the step, from the original.
[[noreturn]] void raise_planner_error(RunState& st) {
  py::error_already_set e = *st.planner_error;
  st.planner_error.reset();
  if (e.matches(PyExc_KeyboardInterrupt)) throw e;
  const std::string msg =
      "robot " + std::to_string(st.error_robot) + ", step " + std::to_string(st.error_step) + ": " + st.error_text;
  e.restore();
  py::raise_from(planner_error_type, msg.c_str());
  throw py::error_already_set();
}

// Ctrl-C between steps: the GIL for a moment, and the signal handlers.
void check_signals() {
  py::gil_scoped_acquire gil;
  if (PyErr_CheckSignals() != 0) throw py::error_already_set();
}

std::shared_ptr<RunState> make_run(const cas::Scenario& s, py::object planner) {
  auto st = std::make_shared<RunState>();
  st->scenario = s;
  cas::PlannerFactory factory;
  if (!planner.is_none()) {
    auto fn = std::shared_ptr<py::object>(new py::object(planner), [](py::object* o) {
      py::gil_scoped_acquire gil;
      delete o;
    });
    factory = python_planner(fn, st);
    st->planner_label = "python";
    if (py::hasattr(planner, "__name__")) st->planner_label += ":" + py::str(planner.attr("__name__")).cast<std::string>();
  }
  {
    py::gil_scoped_release release;
    const auto t0 = Clock::now();
    st->sim = factory ? std::make_unique<cas::Simulation>(s, factory) : std::make_unique<cas::Simulation>(s);
    st->wall_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }
  return st;
}

// Runs up to `count` steps (at most to the end); the GIL is released.
void run_steps(RunState& st, int count) {
  const int total = st.scenario.steps;
  idle(st);
  if (st.failed) throw std::runtime_error("the run stopped in the middle of a step (its planner failed or was interrupted)");
  if (static_cast<int>(st.steps.size()) >= total && count > 0)
    throw std::out_of_range("the run is over: all " + std::to_string(total) + " steps are done");
  st.busy = true;  // the GIL is held: no other thread is between the check and here
  struct Done {
    RunState& st;
    ~Done() { st.busy = false; }  // with the GIL held again (after `release` below)
  } done{st};
  try {
    py::gil_scoped_release release;
    for (int i = 0; i < count && static_cast<int>(st.steps.size()) < total; ++i) {
      const auto t0 = Clock::now();
      cas::StepStatus s = st.sim->step();
      st.wall_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
      st.rows.push_back(st.sim->base_station().last_rows());
      st.steps.push_back(std::move(s));
      check_signals();
    }
  } catch (const PlannerAborted&) {
    st.failed = true;
    raise_planner_error(st);
  } catch (const py::error_already_set&) {
    throw;  // Ctrl-C between two steps: the run can go on
  } catch (...) {
    st.failed = true;
    throw;
  }
}

py::dict step_dict(const cas::StepStatus& s) {
  py::dict d;
  d["step"] = s.step;
  d["error_bound"] = s.error_bound;
  d["empirical_error"] = s.empirical_error;
  d["robots_connected"] = s.robots_connected;
  d["error_probability"] = s.error_probability;
  d["error_probability_halfwidth"] = s.error_probability_halfwidth;
  return d;
}

// metrics.csv's columns as numpy arrays.
py::dict metrics_columns(const RunState& st) {
  idle(st);
  const std::size_t n = st.steps.size();
  py::array_t<std::int64_t> step(n), connected(n);
  py::array_t<double> bound(n), emp(n), ep(n), hw(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& s = st.steps[i];
    step.mutable_at(i) = s.step, connected.mutable_at(i) = s.robots_connected;
    bound.mutable_at(i) = s.error_bound, emp.mutable_at(i) = s.empirical_error;
    ep.mutable_at(i) = s.error_probability, hw.mutable_at(i) = s.error_probability_halfwidth;
  }
  py::dict d;
  d["step"] = step, d["error_bound"] = bound, d["empirical_error"] = emp, d["robots_connected"] = connected;
  d["error_probability"] = ep, d["error_probability_halfwidth"] = hw;
  return d;
}

// trajectories.csv's columns.
py::dict trajectory_columns(const RunState& st) {
  idle(st);
  std::size_t n = 0;
  for (const auto& r : st.rows) n += r.size();
  py::array_t<std::int64_t> step(n), robot(n), connected(n);
  py::array_t<double> x(n), y(n), p(n);
  std::size_t i = 0;
  for (const auto& rows : st.rows)
    for (const auto& r : rows) {
      step.mutable_at(i) = r.step, robot.mutable_at(i) = r.robot, connected.mutable_at(i) = r.connected ? 1 : 0;
      x.mutable_at(i) = r.x_m, y.mutable_at(i) = r.y_m, p.mutable_at(i) = r.power_db;
      ++i;
    }
  py::dict d;
  d["step"] = step, d["robot"] = robot, d["x_m"] = x, d["y_m"] = y, d["connected"] = connected, d["power_db"] = p;
  return d;
}

// Python overrides: "KEY=VALUE", or ("KEY=VALUE", FLAG).
std::vector<cas::Override> overrides_of(const std::vector<py::object>& items) {
  std::vector<cas::Override> out;
  for (const auto& o : items) {
    if (py::isinstance<py::str>(o))
      out.push_back({o.cast<std::string>(), ""});
    else
      out.push_back({o.cast<py::tuple>()[0].cast<std::string>(), o.cast<py::tuple>()[1].cast<std::string>()});
  }
  return out;
}

std::string summary_text(const RunState& st) {
  idle(st);
  cas::StepStatus last = st.steps.empty() ? cas::StepStatus{} : st.steps.back();
  cas::Scenario s = st.scenario;
  if (!st.planner_label.empty()) s.planner.strategy = st.planner_label;
  // The provenance cas_sim records (ResultsWriter::write_scenario): this
  // process's command line, the version and the resolved scenario's hash.
  const nlohmann::json provenance{
      {"argv", cas::process_argv()}, {"version", cas::version()}, {"scenario_hash", cas::scenario_hash(s)}};
  return cas::summary_json(s, st.sim->base_station(), last, st.wall_seconds, provenance.dump());
}

// The files cas_sim writes, by its writer.
void save_run(const RunState& st, const std::string& dir, std::optional<bool> maps) {
  idle(st);
  py::gil_scoped_release release;
  cas::ResultsWriter w(dir, false);
  for (std::size_t i = 0; i < st.steps.size(); ++i) w.write_step(st.steps[i], st.rows[i]);
  const cas::Grid g(st.scenario.workspace);
  if (maps.value_or(g.size() <= 400000)) {
    w.write_maps(st.scenario, st.sim->base_station());
    cas::write_file_atomically(std::filesystem::path(dir) / "field.csv",
                               cas::channel_field_csv(g, st.sim->emulator().field()));
  }
  cas::Scenario s = st.scenario;
  if (!st.planner_label.empty()) s.planner.strategy = st.planner_label;
  if (st.planner_label.empty()) w.write_scenario(s);  // a Python planner is not in a scenario file
  w.write_summary(s, st.sim->base_station(), st.wall_seconds);
}

// The map arrays of the run's current state, [row = iy, column = ix].
py::dict maps_of(const std::shared_ptr<RunState>& st) {
  idle(*st);
  const cas::Grid g(st->scenario.workspace);
  const auto& bs = st->sim->base_station();
  py::dict d;
  d["truth"] = grid_copy(bs.ground_truth(), g.nx(), g.ny());
  d["fused"] = grid_copy(bs.fused_decisions(), g.nx(), g.ny());
  d["error_bound"] = grid_copy(bs.error_bound_map(), g.nx(), g.ny());
  d["error_probability"] = grid_copy(bs.error_probability_map(), g.nx(), g.ny());
  const auto& f = st->sim->emulator().field();
  std::vector<double> power(g.size());
  for (cas::Cell c = 0; c < g.size(); ++c) power[c] = f.power_db(c);
  d["field_db"] = grid_copy(power, g.nx(), g.ny());
  std::vector<double> x(g.nx()), y(g.ny());
  for (int i = 0; i < g.nx(); ++i) x[i] = (i + 0.5) * g.cell_m();
  for (int i = 0; i < g.ny(); ++i) y[i] = (i + 0.5) * g.cell_m();
  d["x_m"] = vec_array(x);
  d["y_m"] = vec_array(y);
  return d;
}

// A robot between steps.
struct RobotView {
  std::shared_ptr<RunState> st;
  std::uint32_t id = 0;
  cas::RobotAgent& agent() const { return idle(*st), st->sim->robot(id); }
  cas::Grid grid() const { return cas::Grid(st->scenario.workspace); }
};

// ---------------------------------------------------------------- studies

// A (point, strategy) or (point, planner function) of a study.
struct StudyCell {
  cas::StudyCell cell;             // label, strategy, the point's values, the scenario
  std::shared_ptr<py::object> fn;  // a planner function, or none
};
struct Cancelled {};  // a run stopped by Ctrl-C or by another run's planner failure

// cas_sim --runs N --strategy ... --sweep ... without the files, by cas_sim's
// own study code: the cells of a cas::Study (every point of the sweep x
// strategy, with their scenarios, labels, seeds and validation), each run by
// simulate_run in run_parallel's threads, its summary.json read into a row of
// runs.csv (runs_csv's text is returned). After each point's strategies, the
// planner functions at that point: the point's scenario (as the scenario's
// own strategy), its planner replaced by the function, labelled by `label`
// (with the point's @KEY=VALUE). The calling thread waits with the GIL
// released, checking for Ctrl-C every 50 ms, which cancels the runs within a
// step. A planner function's failure stops the study (cas.PlannerError);
// another failure is raised after the other runs finished, as run_study does.
std::string study(const cas::Scenario& base, const std::vector<std::string>& strategies,
                  const std::vector<std::string>& sweeps, int runs, int jobs,
                  const std::vector<std::pair<std::string, py::object>>& planners, bool allow_large) {
  cas::StudySpec spec;
  spec.base = base;
  spec.strategies = strategies;
  for (const auto& sw : sweeps) spec.axes.push_back(cas::parse_sweep(sw));
  spec.runs = runs;
  spec.limits = limits_of(allow_large);
  std::vector<std::shared_ptr<py::object>> fns;
  for (const auto& p : planners)
    fns.emplace_back(new py::object(p.second), [](py::object* o) {
      py::gil_scoped_acquire gil;
      delete o;
    });
  std::vector<StudyCell> cells;
  {
    py::gil_scoped_release release;  // every cell's scenario is parsed and validated
    std::optional<cas::Study> built_in, points;
    if (!strategies.empty() || planners.empty()) built_in.emplace(spec);
    if (!planners.empty()) {
      cas::StudySpec at_points = spec;
      at_points.strategies = {base.planner.strategy};
      points.emplace(at_points);
    }
    const std::size_t per_point = built_in ? built_in->spec().strategies.size() : 0;
    const std::size_t n = points ? points->cells().size() : built_in->cells().size() / per_point;
    for (std::size_t p = 0; p < n; ++p) {
      for (std::size_t k = 0; k < per_point; ++k) cells.push_back({built_in->cells()[p * per_point + k], nullptr});
      for (std::size_t f = 0; f < planners.size(); ++f) {
        cas::StudyCell c = points->cells()[p];
        c.label = planners[f].first + c.label.substr(c.strategy.size());
        c.strategy = planners[f].first;
        cells.push_back({std::move(c), fns[f]});
      }
    }
  }
  const std::size_t tasks = cells.size() * static_cast<std::size_t>(runs);
  jobs = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(std::max(1, jobs)), tasks));
  for (const auto& c : cells) cas::check_resources(c.cell.scenario, spec.limits, static_cast<double>(tasks), jobs);
  std::vector<std::string> keys;
  for (const auto& a : spec.axes) keys.push_back(a.key);
  std::vector<cas::RunRow> rows(tasks);
  // A planner run's state: where its function's error is kept, and what a
  // view of its map keeps alive (its simulation).
  std::vector<std::shared_ptr<RunState>> states(tasks);
  for (std::size_t i = 0; i < tasks; ++i)
    if (cells[i / static_cast<std::size_t>(runs)].fn) states[i] = std::make_shared<RunState>();
  std::atomic<bool> cancel{false};
  std::optional<py::error_already_set> interrupted;
  std::vector<std::exception_ptr> errors;
  {
    py::gil_scoped_release release;
    errors = cas::run_parallel(
        tasks, jobs,
        [&](std::size_t i) {
          if (cancel) throw Cancelled{};
          const StudyCell& c = cells[i / static_cast<std::size_t>(runs)];
          cas::Scenario s = c.cell.scenario;
          s.seed = base.seed + i % static_cast<std::size_t>(runs);
          cas::SimulatedRun r;
          struct Keep {  // a planner run's simulation, kept by its state (a failed one too)
            cas::SimulatedRun& r;
            RunState* st;
            ~Keep() {
              if (st) st->sim = std::move(r.sim);
            }
          } keep{r, states[i].get()};
          cas::PlannerFactory factory;
          if (c.fn) {
            states[i]->scenario = s;
            factory = python_planner(c.fn, states[i]);
          }
          try {
            cas::simulate_run(s, factory, r, [&](cas::Simulation&, const cas::StepStatus&) {
              if (cancel) throw Cancelled{};
            });
          } catch (const PlannerAborted&) {
            cancel = true;
            throw;
          } catch (const cas::PlannerChoiceError&) {
            cancel = true;
            throw;
          }
          rows[i] = {c.cell.label, c.cell.strategy, c.cell.values, s.seed,
                     cas::run_metric_fields(cas::summary_json(s, r.sim->base_station(), r.last, r.wall_seconds))};
        },
        {},
        [&] {
          py::gil_scoped_acquire gil;
          if (!interrupted && PyErr_CheckSignals() != 0) {
            interrupted.emplace();
            cancel = true;
          }
        });
  }
  // A stored error's traceback holds the planner's view, whose map keeps its
  // state alive: dropped with the GIL held, the cycle is broken.
  struct DropErrors {
    std::vector<std::shared_ptr<RunState>>& states;
    ~DropErrors() {
      for (auto& s : states)
        if (s) s->planner_error.reset();
    }
  } drop{states};
  if (interrupted) throw *interrupted;
  for (std::size_t i = 0; i < errors.size(); ++i) {
    if (!errors[i]) continue;
    try {
      std::rethrow_exception(errors[i]);
    } catch (const Cancelled&) {
    } catch (const PlannerAborted&) {
      raise_planner_error(*states[i]);
    }
  }
  return cas::runs_csv(keys, rows);
}

}  // namespace

PYBIND11_MODULE(_cas, m) {
  m.doc() = "The compiled core of the cas package (import cas, not cas._cas).";
  planner_error_type = PyErr_NewExceptionWithDoc(
      "cas._cas.PlannerError", "A planner function failed or chose no candidate: the robot, step and message.",
      PyExc_RuntimeError, nullptr);
  m.attr("PlannerError") = py::reinterpret_borrow<py::object>(planner_error_type);

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const cas::ConfigError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const cas::PlannerChoiceError& e) {
      PyErr_SetString(planner_error_type, e.what());
    }
  });

  // ---- scenarios
  py::class_<cas::Scenario>(m, "Scenario", "A resolved, validated scenario (config.hpp).")
      .def_readonly("name", &cas::Scenario::name)
      .def_readonly("seed", &cas::Scenario::seed)
      .def_readonly("steps", &cas::Scenario::steps)
      .def_property_readonly("strategy", [](const cas::Scenario& s) { return s.planner.strategy; })
      .def_property_readonly("robot_count", [](const cas::Scenario& s) { return s.robots.size(); })
      .def("to_yaml", [](const cas::Scenario& s) { return cas::to_yaml(s); })
      .def("to_dict", &scenario_dict);
  // Each override is "KEY=VALUE" (named --set KEY in messages) or a pair
  // ("KEY=VALUE", FLAG): the flag a message names, as cas_sim's --seed,
  // --steps and --strategy are named.
  m.def(
      "load_scenario",
      [](const std::string& path, const std::vector<py::object>& overrides, bool allow_large) {
        const auto ov = overrides_of(overrides);
        py::gil_scoped_release release;
        return cas::load_scenario(path, ov, limits_of(allow_large));
      },
      py::arg("path"), py::arg("overrides"), py::arg("allow_large") = false);
  m.def(
      "parse_scenario",
      [](const std::string& text, const std::string& origin, const std::vector<py::object>& overrides,
         bool allow_large) {
        const auto ov = overrides_of(overrides);
        py::gil_scoped_release release;
        return cas::parse_scenario(text, origin, ov, limits_of(allow_large));
      },
      py::arg("text"), py::arg("origin"), py::arg("overrides"), py::arg("allow_large") = false);
  m.def(
      "variant_overrides", [](const std::string& text) { return cas::parse_variant(text).overrides; },
      "The dotted-key overrides of a strategy entry NAME[:KEY=VALUE]... (cas_sim --strategy).");
  m.def("known_strategies", &cas::known_strategies);
  m.def(
      "check_resources",
      [](const cas::Scenario& s, bool allow_large, double runs, double parallel) {
        cas::check_resources(s, limits_of(allow_large), runs, parallel);
      },
      py::arg("scenario"), py::arg("allow_large"), py::arg("runs"), py::arg("parallel"));

  // ---- planner view
  py::class_<PlannerView>(m, "PlannerView",
                          "One planning step of one robot, as a planner function sees it (eqs. 13-15).")
      .def_readonly("robot", &PlannerView::robot, "the robot's id")
      .def_readonly("step", &PlannerView::step, "the step being planned for (2..steps_total)")
      .def_readonly("steps_total", &PlannerView::steps_total, "the run's length in steps")
      .def_readonly("backlog", &PlannerView::backlog,
                    "int KL(S_k) - C_k of eq. 14: the information sensed since the last delivered map")
      .def_readonly("power_threshold_db", &PlannerView::power_threshold_db, "P_TH in dB (eq. 13)")
      .def_readonly("cell_m", &PlannerView::cell_m, "the cell size in metres")
      .def_property_readonly(
          "position_m", [](const PlannerView& v) { return py::make_tuple(v.position_m[0], v.position_m[1]); },
          "the robot's position (x_m, y_m), a cell centre")
      .def_property_readonly(
          "cell", [](const PlannerView& v) { return py::make_tuple(v.cell_ix, v.cell_iy); },
          "the robot's cell (ix, iy)")
      .def_property_readonly(
          "candidates_m",
          [](const PlannerView& v) {
            py::array_t<double> a({static_cast<py::ssize_t>(v.cand_xy.size() / 2), py::ssize_t{2}});
            std::copy(v.cand_xy.begin(), v.cand_xy.end(), a.mutable_data());
            return a;
          },
          "(n, 2) centres (x_m, y_m) of the candidate cells of eq. 15, in their fixed row-major order")
      .def_property_readonly(
          "candidates_cell",
          [](const PlannerView& v) {
            py::array_t<int> a({static_cast<py::ssize_t>(v.cand_cell.size() / 2), py::ssize_t{2}});
            std::copy(v.cand_cell.begin(), v.cand_cell.end(), a.mutable_data());
            return a;
          },
          "(n, 2) cells (ix, iy) of the candidates")
      .def_property_readonly(
          "mean_db", [](const PlannerView& v) { return vec_array(v.mean_db); },
          "predicted channel power P^ at each candidate, dB (eq. 13)")
      .def_property_readonly(
          "std_db", [](const PlannerView& v) { return vec_array(v.std_db); },
          "its standard deviation delta, dB (eq. 13)")
      .def_property_readonly(
          "log_p_connected", [](const PlannerView& v) { return vec_array(v.log_connect); },
          "log E[lambda] = log Q((P_TH - P^) / delta) per candidate (eq. 13), finite where E[lambda] underflows")
      .def_property_readonly(
          "p_connected",
          [](const PlannerView& v) {
            py::array_t<double> a(v.log_connect.size());
            for (std::size_t i = 0; i < v.log_connect.size(); ++i) a.mutable_at(i) = std::exp(v.log_connect[i]);
            return a;
          },
          "E[lambda] per candidate (eq. 13)")
      .def_property_readonly(
          "sensing", [](const PlannerView& v) { return vec_array(v.sensing); },
          "backlog + gain(c) per candidate: the sensing bracket of eq. 14 (>= 0)")
      .def_property_readonly(
          "information",
          [](const PlannerView& v) { return grid_view(*v.information, v.nx, v.ny, v.owner); },
          "the robot's information sums S per cell, [row = iy, column = ix] (read-only view)")
      .def("__len__", [](const PlannerView& v) { return v.mean_db.size(); })
      .def("__repr__", [](const PlannerView& v) {
        return "<PlannerView robot " + std::to_string(v.robot) + " step " + std::to_string(v.step) + ", " +
               std::to_string(v.mean_db.size()) + " candidates>";
      });

  // ---- runs
  py::class_<RunState, std::shared_ptr<RunState>>(m, "Run", "A simulation, stepped or run to its end.")
      .def(py::init(&make_run), py::arg("scenario"), py::arg("planner") = py::none())
      .def("step",
           [](RunState& st, int count) {
             if (count < 1) throw py::value_error("step(count): count must be at least 1, got " + std::to_string(count));
             run_steps(st, count);
             return step_dict(st.steps.back());
           },
           py::arg("count") = 1)
      .def("run_to_end", [](RunState& st) { run_steps(st, st.scenario.steps - static_cast<int>(st.steps.size())); })
      .def_property_readonly("steps_done", [](const RunState& st) { return st.steps.size(); })
      .def_property_readonly("steps_total", [](const RunState& st) { return st.scenario.steps; })
      .def_property_readonly("robot_count", [](const RunState& st) { return st.sim->robot_count(); })
      .def_readonly("wall_seconds", &RunState::wall_seconds)
      .def_readonly("scenario", &RunState::scenario)
      .def("metrics_columns", &metrics_columns)
      .def("trajectory_columns", &trajectory_columns)
      .def("summary_json", &summary_text)
      .def("save", &save_run, py::arg("dir"), py::arg("maps") = py::none())
      .def("maps", &maps_of)
      .def("poses",
           [](const RunState& st) {
        idle(st);
             const cas::Grid g(st.scenario.workspace);
             py::array_t<double> a({static_cast<py::ssize_t>(st.sim->robot_count()), py::ssize_t{2}});
             for (std::uint32_t i = 0; i < st.sim->robot_count(); ++i) {
               const auto p = g.centre(st.sim->robot(i).position());
               a.mutable_at(i, 0) = p[0], a.mutable_at(i, 1) = p[1];
             }
             return a;
           })
      .def("connected",
           [](const RunState& st) {
        idle(st);
             py::array_t<bool> a(static_cast<py::ssize_t>(st.sim->robot_count()));
             std::fill(a.mutable_data(), a.mutable_data() + a.size(), false);
             if (!st.rows.empty())
               for (const auto& r : st.rows.back()) a.mutable_at(r.robot) = r.connected;
             return a;
           })
      .def("robot",
           [](std::shared_ptr<RunState> st, std::uint32_t i) {
             if (i >= st->sim->robot_count())
               throw py::index_error("robot " + std::to_string(i) + " does not exist (the scenario has " +
                                     std::to_string(st->sim->robot_count()) + ")");
             return RobotView{std::move(st), i};
           })
      .def("fused", [](std::shared_ptr<RunState> st) {
        const cas::Grid g(st->scenario.workspace);
        return grid_view(st->sim->base_station().fused_decisions(), g.nx(), g.ny(), st);
      })
      .def("truth", [](std::shared_ptr<RunState> st) {
        const cas::Grid g(st->scenario.workspace);
        return grid_view(st->sim->base_station().ground_truth(), g.nx(), g.ny(), st);
      })
      .def("error_bound_map", [](const RunState& st) {
        idle(st);
        const cas::Grid g(st.scenario.workspace);
        return grid_copy(st.sim->base_station().error_bound_map(), g.nx(), g.ny());
      })
      .def("error_probability_map", [](const RunState& st) {
        idle(st);
        const cas::Grid g(st.scenario.workspace);
        return grid_copy(st.sim->base_station().error_probability_map(), g.nx(), g.ny());
      });

  py::class_<RobotView>(m, "RobotView", "One robot between steps (read-only).")
      .def_property_readonly("id", [](const RobotView& r) { return r.id; })
      .def_property_readonly("position_m",
                             [](const RobotView& r) {
                               const auto p = r.grid().centre(r.agent().position());
                               return py::make_tuple(p[0], p[1]);
                             },
                             "the robot's position (x_m, y_m), where it sensed at the latest step")
      .def_property_readonly("cell",
                             [](const RobotView& r) {
                               const auto g = r.grid();
                               return py::make_tuple(g.ix(r.agent().position()), g.iy(r.agent().position()));
                             },
                             "the robot's cell (ix, iy)")
      .def_property_readonly("information",
                             [](const RobotView& r) {
                               const auto g = r.grid();
                               return grid_view(r.agent().information_sums(), g.nx(), g.ny(), r.st);
                             },
                             "the information sum S per cell (eqs. 6-7), [iy, ix]: a read-only view that follows the run")
      .def_property_readonly("log_likelihood_ratios",
                             [](const RobotView& r) {
                               const auto g = r.grid();
                               return grid_view(r.agent().log_likelihood_ratios(), g.nx(), g.ny(), r.st);
                             },
                             "the log-likelihood-ratio sum per cell (eq. 3), [iy, ix]: a read-only view")
      .def_property_readonly("decisions",
                             [](const RobotView& r) {
                               const auto g = r.grid();
                               const double t = cas::decision_threshold(r.st->scenario.prior);
                               const auto& llr = r.agent().log_likelihood_ratios();
                               py::array_t<std::uint8_t> a({g.ny(), g.nx()});
                               for (std::size_t c = 0; c < llr.size(); ++c) a.mutable_data()[c] = llr[c] > t ? 1 : 0;
                               return a;
                             },
                             "the robot's binary map (eq. 4: LLR > log((1 - pi0) / pi0)), [iy, ix] (a copy)")
      .def_property_readonly("last_kept_step", [](const RobotView& r) { return r.agent().last_kept_step(); },
                             "kappa: the last step whose message the base station kept (0: none yet)")
      .def_property_readonly("samples", [](const RobotView& r) { return r.agent().predictor().size(); },
                             "the channel measurements the robot's predictor holds")
      .def(
          "predict",
          [](const RobotView& r, py::array_t<double, py::array::c_style | py::array::forcecast> xy) {
            if (xy.ndim() != 2 || xy.shape(1) != 2) throw py::value_error("points: expected an (n, 2) array of x_m, y_m");
            const auto g = r.grid();
            std::vector<cas::Point2> q(xy.shape(0));
            for (py::ssize_t i = 0; i < xy.shape(0); ++i) {
              q[i] = {xy.at(i, 0), xy.at(i, 1)};
              if (!g.cell_at(q[i]))
                throw py::value_error("point " + std::to_string(i) + " (" + std::to_string(q[i][0]) + ", " +
                                      std::to_string(q[i][1]) + ") is outside the workspace");
            }
            std::vector<cas::Prediction> p;
            {
              py::gil_scoped_release release;
              // On a copy: a prediction may fit the covariance parameters, and
              // the robot's own predictor must fit them when its planner asks.
              cas::ChannelPredictor copy = r.agent().predictor();
              copy.predict(g.centre(r.agent().position()), q, p);
            }
            const double p_th = cas::LinkModel(r.st->scenario.channel).power_threshold_db();
            py::array_t<double> mean(p.size()), sd(p.size()), pc(p.size());
            for (std::size_t i = 0; i < p.size(); ++i) {
              mean.mutable_at(i) = p[i].mean_db, sd.mutable_at(i) = p[i].std_db;
              pc.mutable_at(i) = cas::q_function((p_th - p[i].mean_db) / p[i].std_db);  // eq. 13
            }
            return py::make_tuple(mean, sd, pc);
          },
          py::arg("points_m"),
          "(mean_db, std_db, p_connected) at (n, 2) points (x_m, y_m): the channel the robot predicts there now, "
          "from its current cell, and Q((P_TH - mean) / std) (eq. 13). Asked of a copy of its predictor: the "
          "robot is not changed.");

  // ---- studies
  m.def("study", &study, py::arg("scenario"), py::arg("strategies"), py::arg("sweeps"), py::arg("runs"),
        py::arg("jobs"), py::arg("planners") = std::vector<std::pair<std::string, py::object>>{},
        py::arg("allow_large") = false,
        "runs.csv's text of cas_sim --runs RUNS --strategy STRATEGIES --sweep SWEEPS... (each sweep "
        "'KEY=VALUES') with JOBS threads, and of each (label, planner function) at every point; no files.");
  m.def(
      "aggregate_csv",
      [](const std::vector<std::string>& strategy, const std::vector<double>& fb, const std::vector<double>& fe,
         const std::vector<double>& tb, const std::vector<double>& te, const std::vector<double>& cf) {
        std::vector<cas::RunSummary> runs;
        for (std::size_t i = 0; i < strategy.size(); ++i) runs.push_back({strategy[i], 0, fb[i], fe[i], tb[i], te[i], cf[i], 0});
        return cas::aggregate_csv(cas::aggregate(runs));
      },
      "aggregate.csv's text of per-run rows (cas_sim --runs' table).");

  bind_channel(m);
}

