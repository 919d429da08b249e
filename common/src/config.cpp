// YAML <-> Scenario. yaml-cpp is used in this file only.
#include "cas/config.hpp"
#include "cas/estimator.hpp"
#include "cas/maps_output.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

namespace cas {
namespace {

template <class T, class = void>
struct is_visitable : std::false_type {};
struct NullArchive {
  template <class T> void operator()(const char*, T&) {}
};
template <class T>
struct is_visitable<T, std::void_t<decltype(std::declval<T&>().visit(std::declval<NullArchive&>()))>>
    : std::true_type {};

// Where each dotted key came from, for messages.
struct Origins {
  std::string file;
  std::map<std::string, int> line;  // 1-based; absent = default value
  std::map<std::string, std::string> overridden;  // key -> the flag that set it

  std::string where(const std::string& key) const {
    // A key set by a flag, or inside a value that a flag replaced.
    for (std::string k = key;; k = k.substr(0, k.rfind('.'))) {
      if (auto it = overridden.find(k); it != overridden.end()) return it->second;
      if (k.find('.') == std::string::npos) break;
    }
    auto it = line.find(key);
    if (it != line.end() && it->second > 0) return file + ":" + std::to_string(it->second);
    return file;
  }
  [[noreturn]] void fail(const std::string& key, const std::string& msg) const {
    throw ConfigError(where(key) + ": key '" + key + "': " + msg);
  }
};

std::string join(const std::string& a, const std::string& b) { return a.empty() ? b : a + "." + b; }

class Reader {
 public:
  explicit Reader(Origins& o) : o_(o) {}

  template <class T> void read(const YAML::Node& n, const std::string& key, T& out) {
    record(n, key);
    if constexpr (is_visitable<T>::value) {
      read_map(n, key, out);
    } else {
      read_value(n, key, out);
    }
  }

 private:
  void record(const YAML::Node& n, const std::string& key) {
    if (n.Mark().line >= 0) o_.line[key] = n.Mark().line + 1;
  }

  template <class T> void read_map(const YAML::Node& n, const std::string& key, T& out) {
    if (!n.IsMap()) o_.fail(key, "expected a mapping of keys");
    std::set<std::string> known;
    auto field = [&](const char* name, auto& member) {
      known.insert(name);
      const YAML::Node child = n[name];
      if (child) read(child, join(key, name), member);
    };
    out.visit(field);
    for (const auto& kv : n) {
      const std::string k = kv.first.Scalar();  // a plain, unique key: check_tree
      if (!known.count(k)) {
        std::string list;
        for (const auto& s : known) list += (list.empty() ? "" : ", ") + s;
        record(kv.first, join(key, k));
        o_.fail(join(key, k), "unknown key (known here: " + list + ")");
      }
    }
  }

  template <class T> T scalar(const YAML::Node& n, const std::string& key, const char* what) {
    if (!n.IsScalar()) o_.fail(key, std::string("expected ") + what);
    try {
      return n.as<T>();
    } catch (const YAML::Exception&) {
      o_.fail(key, std::string("expected ") + what + ", got '" + n.Scalar() + "'");
    }
  }

  void read_value(const YAML::Node& n, const std::string& key, double& out) {
    out = scalar<double>(n, key, "a number");
    if (!std::isfinite(out)) o_.fail(key, "must be finite");
  }
  void read_value(const YAML::Node& n, const std::string& key, int& out) {
    out = scalar<int>(n, key, "an integer");
  }
  void read_value(const YAML::Node& n, const std::string& key, std::uint64_t& out) {
    if (!n.IsScalar()) o_.fail(key, "expected a non-negative integer");
    const auto v = parse_unsigned(n.Scalar());
    if (!v) o_.fail(key, "expected a non-negative integer up to " + std::to_string(UINT64_MAX) + ", got '" + n.Scalar() + "'");
    out = *v;
  }
  void read_value(const YAML::Node& n, const std::string& key, bool& out) {
    out = scalar<bool>(n, key, "true or false");
  }
  void read_value(const YAML::Node& n, const std::string& key, std::string& out) {
    out = scalar<std::string>(n, key, "a string");
  }
  void read_value(const YAML::Node& n, const std::string& key, Point2& out) {
    if (!n.IsSequence() || n.size() != 2) o_.fail(key, "expected a point [x, y] in metres");
    for (std::size_t i = 0; i < 2; ++i) read_value(n[i], key, out[i]);
  }
  template <class T> void read_value(const YAML::Node& n, const std::string& key, std::vector<T>& out) {
    if (!n.IsSequence()) o_.fail(key, "expected a list");
    out.clear();
    for (std::size_t i = 0; i < n.size(); ++i) {
      T item{};
      read(n[i], key + "." + std::to_string(i), item);
      out.push_back(item);
    }
  }

  Origins& o_;
};

class Writer {
 public:
  explicit Writer(YAML::Emitter& e) : e_(e) {}
  template <class T> void write(const T& v) {
    if constexpr (is_visitable<T>::value) {
      e_ << YAML::BeginMap;
      auto field = [&](const char* name, auto& member) {
        e_ << YAML::Key << name << YAML::Value;
        write(member);
      };
      const_cast<T&>(v).visit(field);
      e_ << YAML::EndMap;
    } else {
      value(v);
    }
  }

 private:
  void value(double v) { e_ << v; }
  void value(int v) { e_ << v; }
  void value(std::uint64_t v) { e_ << v; }
  void value(bool v) { e_ << YAML::TrueFalseBool << v; }
  void value(const std::string& v) { e_ << v; }
  void value(const Point2& p) { e_ << YAML::Flow << YAML::BeginSeq << p[0] << p[1] << YAML::EndSeq; }
  template <class T> void value(const std::vector<T>& v) {
    e_ << YAML::BeginSeq;
    for (const auto& x : v) write(x);
    e_ << YAML::EndSeq;
  }
  YAML::Emitter& e_;
};

// Before anything is read: every key a plain scalar and unique in its
// mapping, no explicit tags, and a bounded number of nodes (aliases can make a
// small file a huge tree). `origin` is the file (with lines) or "--set KEY".
class TreeCheck {
 public:
  TreeCheck(std::string origin, bool lines) : origin_(std::move(origin)), lines_(lines) {}
  void run(const YAML::Node& n, const std::string& key, int depth = 0) {
    if (++nodes_ > kMaxNodes)
      throw ConfigError(origin_ + ": more than " + std::to_string(kMaxNodes) + " YAML nodes (aliases?)");
    // A scenario nests 4 levels (robots.0.start_m.1); an anchor holding its
    // own alias is a cycle (found by fuzz_scenario_yaml).
    if (depth > kMaxDepth)
      fail(n, key.substr(0, 200), "nested deeper than " + std::to_string(kMaxDepth) + " levels (an alias of itself?)");
    check_tag(n, key);
    if (n.IsMap()) {
      std::map<std::string, int> seen;
      for (const auto& kv : n) {
        const std::string where = key.empty() ? "(top level)" : key;
        if (!kv.first.IsScalar())
          fail(kv.first, where, "a key must be a plain name, not a list or a mapping");
        const std::string k = kv.first.Scalar();
        check_tag(kv.first, join(key, k));
        const int line = kv.first.Mark().line + 1;
        auto [it, fresh] = seen.emplace(k, line);
        if (!fresh) fail(kv.first, join(key, k), "duplicate key (first at line " + std::to_string(it->second) + ")");
        run(kv.second, join(key, k), depth + 1);
      }
    } else if (n.IsSequence()) {
      for (std::size_t i = 0; i < n.size(); ++i) run(n[i], join(key, std::to_string(i)), depth + 1);
    }
  }

 private:
  static constexpr std::size_t kMaxNodes = 1000000;
  static constexpr int kMaxDepth = 32;
  void check_tag(const YAML::Node& n, const std::string& key) const {
    const std::string& t = n.Tag();
    if (!t.empty() && t != "?" && t != "!") fail(n, key, "explicit YAML tags are not supported (got '" + t + "')");
  }
  [[noreturn]] void fail(const YAML::Node& n, const std::string& key, const std::string& msg) const {
    std::string at = origin_;
    if (lines_ && n.Mark().line >= 0) at += ":" + std::to_string(n.Mark().line + 1);
    throw ConfigError(at + ": key '" + key + "': " + msg);
  }
  std::string origin_;
  bool lines_;
  std::size_t nodes_ = 0;
};

// Counts the documents of a YAML stream (the first two), from the parser's events.
class DocumentStarts : public YAML::EventHandler {
 public:
  std::vector<YAML::Mark> marks;
  void OnDocumentStart(const YAML::Mark& m) override { marks.push_back(m); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t, const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

// YAML text -> exactly one document (an empty text is a null document).
// Not YAML::LoadAll: on a stray ',' at the top level yaml-cpp 0.7 reports a
// new document forever without reading on (found by fuzz_scenario_set), so at
// most two documents are asked for.
YAML::Node load_one_document(const std::string& text, const std::string& origin, bool lines) {
  auto at = [&](const YAML::Mark& m) {
    return lines && m.line >= 0 ? origin + ":" + std::to_string(m.line + 1) : origin;
  };
  try {
    std::istringstream in(text);
    YAML::Parser parser(in);
    DocumentStarts docs;
    for (int i = 0; i < 2 && parser.HandleNextDocument(docs); ++i) {
    }
    if (docs.marks.size() > 1) {
      const YAML::Mark& m = docs.marks[1];
      if (m.pos == docs.marks[0].pos)
        throw ConfigError(at(m) + ": not valid YAML: stray '" +
                          (m.pos >= 0 && static_cast<std::size_t>(m.pos) < text.size() ? text.substr(m.pos, 1) : "?") +
                          "' at the top level");
      throw ConfigError(at(m) + ": a second YAML document ('---'); a scenario is one document");
    }
    return YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    throw ConfigError(at(e.mark) + ": not valid YAML: " + e.msg);
  } catch (const YAML::Exception& e) {
    throw ConfigError(origin + ": not valid YAML: " + e.msg);
  }
}

// --set a.b.c=value: the value is parsed as YAML (numbers, lists, booleans).
// Messages name `ov.flag`, or "--set KEY" where it is empty.
void apply_override(YAML::Node& root, const Override& ov, Origins& o) {
  const std::string& spec = ov.spec;
  const auto eq = spec.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError((ov.flag.empty() ? "--set " + spec : ov.flag) +
                      ": expected KEY=VALUE with a dotted key, e.g. workspace.cell_m=0.25");
  const std::string key = spec.substr(0, eq);
  const std::string flag = ov.flag.empty() ? "--set " + key : ov.flag;
  const YAML::Node value = load_one_document(spec.substr(eq + 1), flag, false);
  TreeCheck(flag, false).run(value, key);
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) {
    if (p.empty()) throw ConfigError(flag + ": empty component in the dotted key");
    parts.push_back(p);
  }
  if (key.back() == '.') throw ConfigError(flag + ": empty component in the dotted key");
  YAML::Node cur = root;
  std::string prefix;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const std::string& p = parts[i];
    const bool last = i + 1 == parts.size();
    if (cur.IsScalar())
      throw ConfigError(flag + ": '" + prefix + "' is a value, not a mapping or a list, so it has no '" + p +
                        "'");
    if (cur.IsSequence()) {
      const auto idx = parse_unsigned(p);
      if (!idx) throw ConfigError(flag + ": '" + p + "' must be a list index (digits only)");
      if (*idx >= cur.size())
        throw ConfigError(flag + ": index " + p + " is past the end of the list (" +
                          std::to_string(cur.size()) + " items)");
      if (last) {
        cur[*idx] = value;
      } else {
        YAML::Node next = cur[*idx];
        cur.reset(next);
      }
    } else {
      if (last) {
        cur[p] = value;
      } else {
        if (!cur[p]) cur[p] = YAML::Node(YAML::NodeType::Map);
        YAML::Node next = cur[p];
        cur.reset(next);
      }
    }
    prefix = join(prefix, p);
  }
  o.overridden[key] = flag;
}

bool inside(const Scenario& s, const Point2& p) {
  return p[0] >= 0.0 && p[1] >= 0.0 && p[0] < s.workspace.width_m && p[1] < s.workspace.height_m;
}

std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
std::string fmt_g(double v) {
  std::ostringstream os;
  os.precision(3);
  os << v;
  return os.str();
}

constexpr double kMinLengthM = 1e-6;       // a micrometre
constexpr double kMaxLengthM = 1e7;        // ten thousand kilometres
constexpr double kMinInformation = 1e-9;   // A^2 / sigma^2 per look
constexpr double kMaxInformation = 1e6;

// Geometry of the resource estimate: cells of the grid and of a disk.
struct Footprint {
  double cells = 0, robots = 0, steps = 0;
  double sensing_disk = 0, motion_disk = 0;  // offsets per disk
  double samples = 0;                        // per robot predictor, at most
  double neighbourhood = 0;
};

Footprint footprint(const Scenario& s) {
  Footprint f;
  const auto& w = s.workspace;
  const double nx = std::round(w.width_m / w.cell_m), ny = std::round(w.height_m / w.cell_m);
  f.cells = nx * ny;
  f.robots = static_cast<double>(s.robots.size());
  f.steps = s.steps;
  // Grid::disk scans a square of half side min(r / h, nx + ny) + 2 cells.
  auto disk = [&](double radius_m) {
    const double r = std::min(radius_m / w.cell_m, nx + ny) + 2;
    return std::min(4 * r * r, 3.2 * (r + 1) * (r + 1));
  };
  f.sensing_disk = disk(s.sensing.range_m);
  f.motion_disk = disk(s.motion.d_max_m);
  const double survey = std::round(s.assessment.prior_fraction * f.cells);
  f.samples = std::min<double>(s.assessment.max_trend_samples,
                               survey + f.steps * (s.assessment.share_measurements ? f.robots : 1));
  f.neighbourhood = s.assessment.neighbourhood;
  return f;
}

std::string human_bytes(double b) {
  const char* unit[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  int u = 0;
  while (b >= 1024 && u < 6) b /= 1024, ++u;
  return fmt_g(b) + " " + unit[u];
}

// Checks one run's estimate against the limits; `fail(key, message)` throws.
template <class Fail>
void check_footprint(const Scenario& s, const ResourceLimits& lim, double runs, double parallel, Fail fail) {
  const Footprint f = footprint(s);
  const ResourceEstimate e = estimate_resources(s, runs, parallel);
  const std::string raise = "; a smaller scenario, or --allow-large (cas_sim, cas_channel) raises the limit 64-fold";
  // Which key dominates: the largest term of the estimate, each relative to
  // the paper scenario where a multiplier is shared.
  auto pick = [](std::initializer_list<std::pair<const char*, double>> terms) {
    const char* best = terms.begin()->first;
    double v = -1;
    for (const auto& [k, x] : terms)
      if (x > v) v = x, best = k;
    return best;
  };
  if (e.memory_bytes > lim.memory_bytes) {
    const char* key = pick({{"workspace.cell_m", f.cells * 100},
                            {"robots", f.cells * 32 * f.robots},
                            {"sensing.range_m", f.robots * f.sensing_disk * 48},
                            {"motion.d_max_m", f.robots * f.motion_disk * 48},
                            {"assessment.max_trend_samples", f.robots * 8 * f.samples * f.samples}});
    fail(key, "the scenario needs about " + human_bytes(e.memory_bytes) + " of memory (" + fmt_g(f.cells) +
                  " cells, " + fmt_g(f.robots) + " robots, sensing disk of " + fmt_g(f.sensing_disk) +
                  " cells, motion disk of " + fmt_g(f.motion_disk) + "), above the limit of " +
                  human_bytes(lim.memory_bytes) + raise);
  }
  if (e.work > lim.work) {
    const double step_cost = f.motion_disk * f.sensing_disk, field = f.cells * 40;
    const char* key = field > f.steps * f.robots * step_cost
                          ? "workspace.cell_m"
                          : pick({{"steps", f.steps / 150},
                                  {"robots", f.robots / 3},
                                  {"sensing.range_m", f.sensing_disk / 160},
                                  {"motion.d_max_m", f.motion_disk / 80},
                                  {"assessment.neighbourhood", f.neighbourhood / 24}});
    fail(key, "the scenario needs about " + fmt_g(e.work) + " operations (" + fmt_g(runs) + " run(s) of " +
                  fmt_g(f.steps) + " steps x " + fmt_g(f.robots) + " robots, motion disk " + fmt_g(f.motion_disk) +
                  " x sensing disk " + fmt_g(f.sensing_disk) + " cells per robot-step), above the limit of " +
                  fmt_g(lim.work) + raise);
  }
  if (e.output_bytes > lim.output_bytes)
    fail(f.steps / 150 >= f.robots / 3 ? "steps" : "robots",
         "the results would be about " + human_bytes(e.output_bytes) + " (" + fmt_g(runs) + " run(s) of " +
             fmt_g(f.steps) + " steps x " + fmt_g(f.robots) + " robots), above the limit of " +
             human_bytes(lim.output_bytes) + raise);
}

void validate(const Scenario& s, const Origins& o, const ResourceLimits& limits) {
  if (s.steps < 1) o.fail("steps", "must be at least 1 (got " + std::to_string(s.steps) + ")");
  const auto& w = s.workspace;
  if (!(w.cell_m >= kMinLengthM && w.cell_m <= kMaxLengthM))
    o.fail("workspace.cell_m", w.cell_m > 0 ? "must be in [" + num(kMinLengthM) + ", " + num(kMaxLengthM) +
                                                  "] m (got " + num(w.cell_m) + ")"
                                            : "must be > 0 (got " + num(w.cell_m) + ")");
  if (!(w.width_m > 0)) o.fail("workspace.width_m", "must be > 0 (got " + num(w.width_m) + ")");
  if (!(w.height_m > 0)) o.fail("workspace.height_m", "must be > 0 (got " + num(w.height_m) + ")");
  for (auto [key, len] : {std::pair<const char*, double>{"workspace.width_m", w.width_m},
                          {"workspace.height_m", w.height_m}}) {
    if (len > kMaxLengthM) o.fail(key, "at most " + num(kMaxLengthM) + " m (got " + num(len) + ")");
    const double cells = len / w.cell_m;
    if (std::round(cells) < 1)
      o.fail(key, "must hold at least one cell of cell_m " + num(w.cell_m) + " (got " + num(len) + ")");
    if (std::abs(cells - std::round(cells)) > 1e-6 * std::max(1.0, cells))
      o.fail(key, "must be a whole number of cells of cell_m " + num(w.cell_m) + " (got " + num(len) + ")");
    if (std::round(cells) > 65535)
      o.fail(key, "more than 65535 cells along one side (got " + num(std::round(cells)) + ")");
  }
  for (double v : s.base_station.position_m)
    if (!(std::abs(v) <= kMaxLengthM))
      o.fail("base_station.position_m", "coordinates must be within +-" + num(kMaxLengthM) + " m");
  if (s.targets.density < 0 || s.targets.density > 1)
    o.fail("targets.density", "must be a probability in [0, 1] (got " + num(s.targets.density) + ")");
  for (std::size_t i = 0; i < s.targets.positions_m.size(); ++i)
    if (!inside(s, s.targets.positions_m[i]))
      o.fail("targets.positions_m." + std::to_string(i), "target outside the workspace");
  if (!(s.prior > 0 && s.prior < 1))
    o.fail("prior", "must be a probability in (0, 1) (got " + num(s.prior) + ")");
  if (s.robots.empty()) o.fail("robots", "at least one robot is needed");
  if (s.robots.size() > kMaxRobots)
    o.fail("robots", "at most " + std::to_string(kMaxRobots) + " robots (got " + std::to_string(s.robots.size()) + ")");
  for (std::size_t i = 0; i < s.robots.size(); ++i)
    if (!inside(s, s.robots[i].start_m))
      o.fail("robots." + std::to_string(i) + ".start_m",
             "robot " + std::to_string(i) + " starts outside the workspace [0, " + num(w.width_m) + ") x [0, " +
                 num(w.height_m) + ")");
  if (!(s.motion.d_max_m >= w.cell_m))
    o.fail("motion.d_max_m", "must be at least one cell (" + num(w.cell_m) + " m), got " + num(s.motion.d_max_m));
  const auto& se = s.sensing;
  if (!(se.A > 0)) o.fail("sensing.A", "must be > 0 (got " + num(se.A) + ")");
  if (!(se.A <= 1e6)) o.fail("sensing.A", "at most 1e6 (got " + num(se.A) + ")");
  if (!(se.nu >= 0)) o.fail("sensing.nu", "must be >= 0 (got " + num(se.nu) + ")");
  if (!(se.epsilon > 0)) o.fail("sensing.epsilon", "must be > 0 (got " + num(se.epsilon) + ")");
  if (!(se.range_m > 0)) o.fail("sensing.range_m", "must be > 0 (got " + num(se.range_m) + ")");
  {
    // The information per look, w = A^2 / (nu d^2 + epsilon), between the
    // disk's centre and its edge: positive (or nothing is ever learned and the
    // maps stop growing) and small enough that sums over a run stay finite.
    const double w_max = se.A * se.A / se.epsilon;
    const double edge = std::min(se.range_m, std::hypot(w.width_m, w.height_m));
    const double w_min = se.A * se.A / (se.nu * edge * edge + se.epsilon);
    if (!(w_max <= kMaxInformation))
      o.fail("sensing.epsilon", "the information per look A^2/epsilon = " + num(w_max) + " exceeds " +
                                    num(kMaxInformation) + " (A " + num(se.A) + ", epsilon " + num(se.epsilon) + ")");
    if (!(w_min >= kMinInformation))
      o.fail(se.nu * edge * edge > se.epsilon ? "sensing.nu" : "sensing.A",
             "the information per look A^2/(nu d^2 + epsilon) at the disk's edge is " + num(w_min) + ", below " +
                 num(kMinInformation) + ": nothing would be learned");
  }
  const auto& c = s.channel;
  if (!(c.xi_db >= 0)) o.fail("channel.xi_db", "must be >= 0 (got " + num(c.xi_db) + ")");
  if (!(c.beta_m > 0)) o.fail("channel.beta_m", "must be > 0 (got " + num(c.beta_m) + ")");
  if (!(c.beta_m <= kMaxLengthM)) o.fail("channel.beta_m", "at most " + num(kMaxLengthM) + " m");
  if (!(c.omega_db > 0)) o.fail("channel.omega_db", "must be > 0 (got " + num(c.omega_db) + ")");
  if (!(c.min_distance_m > 0)) o.fail("channel.min_distance_m", "must be > 0 (got " + num(c.min_distance_m) + ")");
  if (!(c.min_distance_m >= kMinLengthM && c.min_distance_m <= kMaxLengthM))
    o.fail("channel.min_distance_m", "must be in [" + num(kMinLengthM) + ", " + num(kMaxLengthM) + "] m");
  {
    // Every power of the field stays within +-kMaxFieldPowerDb: path loss over
    // the distances the workspace spans, and ten standard deviations of
    // shadowing and multipath.
    const auto& b = s.base_station.position_m;
    const double far = std::hypot(std::max(std::abs(b[0]), std::abs(w.width_m - b[0])),
                                  std::max(std::abs(b[1]), std::abs(w.height_m - b[1])));
    const double log_span = std::max(std::abs(std::log10(c.min_distance_m)),
                                     std::abs(std::log10(std::max(far, c.min_distance_m))));
    const std::pair<const char*, double> terms[] = {{"channel.K_db", std::abs(c.K_db)},
                                                    {"channel.n_pl", 10 * std::abs(c.n_pl) * log_span},
                                                    {"channel.xi_db", 10 * c.xi_db},
                                                    {"channel.omega_db", 10 * c.omega_db}};
    double total = 0;
    const std::pair<const char*, double>* big = &terms[0];
    for (const auto& t : terms) {
      total += t.second;
      if (t.second > big->second) big = &t;
    }
    if (!(total <= kMaxFieldPowerDb))
      o.fail(big->first, "the channel power could reach " + num(total) + " dB (|K_db| + 10 |n_pl| log10 of the "
                         "distances + 10 (xi_db + omega_db)), beyond +-" + num(kMaxFieldPowerDb) + " dB");
    if (!(std::abs(c.noise_db) <= kMaxFieldPowerDb))
      o.fail("channel.noise_db", "must be within +-" + num(kMaxFieldPowerDb) + " dB (got " + num(c.noise_db) + ")");
    if (!(std::abs(c.noise_db + c.snr_threshold_db) <= kMaxFieldPowerDb))
      o.fail("channel.snr_threshold_db", "the power threshold noise_db + snr_threshold_db must be within +-" +
                                             num(kMaxFieldPowerDb) + " dB");
  }
  const auto& a = s.assessment;
  if (a.prior_fraction < 0 || a.prior_fraction > 1)
    o.fail("assessment.prior_fraction", "must be a fraction in [0, 1] (got " + num(a.prior_fraction) + ")");
  if (a.neighbourhood < 1) o.fail("assessment.neighbourhood", "must be at least 1");
  if (a.neighbourhood > 1024) o.fail("assessment.neighbourhood", "at most 1024");
  if (a.max_trend_samples < 2) o.fail("assessment.max_trend_samples", "must be at least 2");
  if (a.max_trend_samples > 65536) o.fail("assessment.max_trend_samples", "at most 65536");
  if (const auto est = known_estimators(); std::find(est.begin(), est.end(), a.estimator) == est.end())
    o.fail("assessment.estimator", "unknown estimator '" + a.estimator + "' (known: ml, variogram)");
  if (a.predictive != "plugin" && a.predictive != "posterior")
    o.fail("assessment.predictive", "unknown predictive '" + a.predictive + "' (known: plugin, posterior)");
  const auto known = known_strategies();
  if (std::find(known.begin(), known.end(), s.planner.strategy) == known.end()) {
    std::string list;
    for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
    o.fail("planner.strategy", "unknown strategy '" + s.planner.strategy + "' (known: " + list + ")");
  }
  if (!(s.planner.lane_spacing_m >= 0)) o.fail("planner.lane_spacing_m", "must be >= 0");
  const HorizonConfig& h = s.planner.horizon;
  if (h.steps < 1 || h.steps > 16) o.fail("planner.horizon.steps", "must be in 1..16");
  // Bounded, so that the search's work per step stays bounded too.
  if (h.beam_width < 1 || h.beam_width > 256) o.fail("planner.horizon.beam_width", "must be in 1..256");
  if (h.branching < 1 || h.branching > 64) o.fail("planner.horizon.branching", "must be in 1..64");
  if (!(h.connect_weight >= 0) || !std::isfinite(h.connect_weight))
    o.fail("planner.horizon.connect_weight", "must be finite and >= 0");
  if (!(h.final_weight >= 0) || !std::isfinite(h.final_weight))
    o.fail("planner.horizon.final_weight", "must be finite and >= 0");
  if (h.objective != "bound" && h.objective != "error_probability")
    o.fail("planner.horizon.objective", "unknown objective '" + h.objective + "' (known: bound, error_probability)");
  if (!(h.territory_weight >= 0 && h.territory_weight <= 1))
    o.fail("planner.horizon.territory_weight", "must be in [0, 1]");
  if (s.planner.strategy == "lawnmower") {
    const double spacing = s.planner.lane_spacing_m > 0 ? s.planner.lane_spacing_m : 1.5 * se.range_m;
    if (!(spacing >= w.cell_m))
      o.fail("planner.lane_spacing_m", "lawnmower lanes " + num(spacing) + " m apart (0 = 1.5 x sensing.range_m) "
                                       "must be at least one cell (" + num(w.cell_m) + " m)");
  }
  check_footprint(s, limits, 1, 1, [&](const char* key, const std::string& msg) { o.fail(key, msg); });
}

}  // namespace

namespace {
// A scenario's `name` (the results' default folder is results/<name>-<seed>):
// a file stem: no '/', no control characters, not "." or "..".
bool valid_name(const std::string& n) {
  if (n.empty() || n.size() > 255 || n == "." || n == "..") return false;
  return std::none_of(n.begin(), n.end(), [](char c) { return c == '/' || static_cast<unsigned char>(c) < 0x20; });
}

// `named` (if given) tells whether the text (or an override) set `name`.
Scenario parse(const std::string& yaml_text, const std::string& origin, const std::vector<Override>& overrides,
               const ResourceLimits& limits, bool require_keys, bool* named = nullptr) {
  Origins o;
  o.file = origin;
  YAML::Node root = load_one_document(yaml_text, origin, true);
  if (!root || root.IsNull()) {
    if (require_keys)
      throw ConfigError(origin + ": no scenario keys (an empty file would run the defaults; write 'seed: 1' for "
                        "those)");
    root = YAML::Node(YAML::NodeType::Map);
  }
  if (!root.IsMap()) throw ConfigError(origin + ": expected a mapping of scenario keys at the top level");
  TreeCheck(origin, true).run(root, "");
  Scenario s;
  try {
    for (const auto& spec : overrides) apply_override(root, spec, o);
    // `name` is not a field of the visit() lists (to_yaml and the run id
    // leave it out): the loader takes it here, before the fields are read.
    const YAML::Node& croot = root;
    if (const YAML::Node n = croot["name"]) {
      if (n.Mark().line >= 0) o.line["name"] = n.Mark().line + 1;
      if (!n.IsScalar() || !valid_name(n.Scalar()))
        o.fail("name", "expected a file name (no '/', no control characters): it names the results folder");
      s.name = n.Scalar();
      root.remove("name");
      if (named) *named = true;
    }
    Reader r(o);
    r.read(root, "", s);
  } catch (const YAML::Exception& e) {  // a safety net: every case above is checked first
    throw ConfigError(origin + ": " + e.msg);
  }
  validate(s, o, limits);
  return s;
}

std::vector<Override> as_set_flags(const std::vector<std::string>& specs) {
  std::vector<Override> out;
  for (const auto& spec : specs) out.push_back({spec, ""});
  return out;
}
}  // namespace

Scenario parse_scenario(const std::string& yaml_text, const std::string& origin, const std::vector<Override>& overrides,
                        const ResourceLimits& limits) {
  return parse(yaml_text, origin, overrides, limits, false);
}
Scenario parse_scenario(const std::string& yaml_text, const std::string& origin,
                        const std::vector<std::string>& overrides, const ResourceLimits& limits) {
  return parse_scenario(yaml_text, origin, as_set_flags(overrides), limits);
}
Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides,
                       const ResourceLimits& limits) {
  return load_scenario(path, as_set_flags(overrides), limits);
}

Scenario load_scenario(const std::string& path, const std::vector<Override>& overrides,
                       const ResourceLimits& limits) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw ConfigError(path + ": is a folder, not a scenario file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open the scenario file");
  // A bounded read: /dev/zero or a huge file must not exhaust the memory.
  // In 64 KiB pieces: a scenario is a few hundred bytes, and zeroing the
  // whole 4 MiB bound first cost ~1 ms of page faults a process.
  std::string text;
  for (char piece[1 << 16]; text.size() <= kMaxScenarioBytes && in;) {
    in.read(piece, sizeof piece);
    text.append(piece, static_cast<std::size_t>(in.gcount()));
  }
  if (text.size() > kMaxScenarioBytes)
    throw ConfigError(path + ": larger than " + std::to_string(kMaxScenarioBytes >> 20) + " MiB: not a scenario file");
  if (text.empty()) throw ConfigError(path + ": empty file (0 bytes)");
  if (text.find('\0') != std::string::npos) throw ConfigError(path + ": not a text file (holds NUL bytes)");
  bool named = false;
  Scenario s = parse(text, path, overrides, limits, true, &named);
  if (!named) s.name = std::filesystem::path(path).stem().string();
  return s;
}

ResourceLimits ResourceLimits::large() {
  ResourceLimits l;
  l.memory_bytes *= 64;
  l.work *= 64;
  l.output_bytes *= 64;
  return l;
}

ResourceEstimate estimate_resources(const Scenario& s, double runs, double parallel) {
  const Footprint f = footprint(s);
  ResourceEstimate e;
  // Per cell: the field and its FFT embedding, the base station's state, and
  // per robot its maps (LLR, S, I(S), targets) and the base station's slot.
  const double per_run = f.cells * (100 + 32 * f.robots) + f.robots * 48 * (f.sensing_disk + f.motion_disk) +
                         f.robots * 8 * f.samples * f.samples;
  e.memory_bytes = per_run * std::max(1.0, std::min(parallel, runs));
  // Per robot-step: every candidate's sensing gain over the disk, kriging in
  // the neighbourhood, and the base station's rebuild of the disk; per run the
  // field's FFT.
  const double robot_step = f.motion_disk * f.sensing_disk + f.motion_disk * f.neighbourhood +
                            f.neighbourhood * f.neighbourhood * f.neighbourhood + 3 * f.sensing_disk;
  e.work = runs * (f.steps * f.robots * robot_step + f.cells * 40);
  // metrics.csv and trajectories.csv rows; maps.csv and field.csv where
  // written by default (maps_by_default).
  e.output_bytes = runs * (f.steps * (60 + 60 * f.robots) + (maps_by_default(f.cells) ? f.cells * 90 : 0));
  return e;
}

void check_resources(const Scenario& s, const ResourceLimits& limits, double runs, double parallel) {
  check_footprint(s, limits, runs, parallel, [&](const char* key, const std::string& msg) {
    throw ConfigError(std::string(runs > 1 ? "--runs" : "scenario") + ": key '" + key + "': " + msg);
  });
}

std::optional<std::uint64_t> parse_unsigned(const std::string& text) {
  if (text.empty() || text.size() > 20) return std::nullopt;
  std::uint64_t v = 0;
  for (char ch : text) {
    if (ch < '0' || ch > '9') return std::nullopt;
    const std::uint64_t d = static_cast<std::uint64_t>(ch - '0');
    if (v > (UINT64_MAX - d) / 10) return std::nullopt;
    v = v * 10 + d;
  }
  return v;
}

std::string to_yaml(const Scenario& s) {
  YAML::Emitter e;
  e.SetDoublePrecision(17);
  Writer w(e);
  w.write(s);
  return std::string(e.c_str()) + "\n";
}

namespace {
// The commas of `text` outside brackets, braces and quotes.
std::vector<std::string> split_top_level(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  int depth = 0;
  char quote = 0;
  for (const char c : text) {
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
    } else if (c == '[' || c == '{') {
      ++depth;
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    } else if (c == ',' && depth == 0) {
      out.push_back(cur);
      cur.clear();
      continue;
    }
    cur += c;
  }
  out.push_back(cur);
  return out;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

std::string flow_text(const YAML::Node& n) {
  YAML::Emitter e;
  e.SetDoublePrecision(17);
  e << YAML::Flow << n;
  return e.c_str();
}
}  // namespace

std::vector<std::string> parse_sweep_values(const std::string& key, const std::string& text) {
  const std::string where = "--sweep " + key + "=" + text;
  std::vector<std::string> raw;
  const std::string t = trim(text);
  bool list = false;
  if (!t.empty() && t.front() == '[') {
    try {
      const YAML::Node n = load_one_document(t, where, false);
      if (n.IsSequence()) {
        list = true;
        for (const auto& item : n) raw.push_back(flow_text(item));
      }
    } catch (const ConfigError&) {  // not one flow list: "[1,1],[2,2]"
    }
  }
  if (!list)
    for (const auto& part : split_top_level(text)) raw.push_back(trim(part));
  if (raw.empty()) throw ConfigError(where + ": no values");
  std::vector<std::string> out;
  for (const auto& r : raw) {
    if (r.empty()) throw ConfigError(where + ": an empty value (values are separated by commas)");
    const YAML::Node n = load_one_document(r, where + ": value '" + r + "'", false);
    if (!n || n.IsNull()) throw ConfigError(where + ": value '" + r + "' is empty (null)");
    const std::string v = n.IsScalar() ? r : flow_text(n);
    if (std::find(out.begin(), out.end(), v) != out.end())
      throw ConfigError(where + ": value '" + v + "' is given twice" +
                        (list ? " (a flow list [A, B] lists the values; one list value is [[1, 1]])" : ""));
    out.push_back(v);
  }
  return out;
}

}  // namespace cas
