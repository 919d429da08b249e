// YAML <-> Scenario. yaml-cpp is used in this file only.
#include "cas/config.hpp"
#include "cas/estimator.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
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
  std::set<std::string> overridden;

  std::string where(const std::string& key) const {
    if (overridden.count(key)) return "--set " + key;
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
      const std::string k = kv.first.as<std::string>();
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
    if (n.IsScalar() && !n.Scalar().empty() && n.Scalar()[0] == '-')
      o_.fail(key, "expected a non-negative integer, got '" + n.Scalar() + "'");
    out = scalar<std::uint64_t>(n, key, "a non-negative integer");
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

// --set a.b.c=value: the value is parsed as YAML (numbers, lists, booleans).
void apply_override(YAML::Node& root, const std::string& spec, Origins& o) {
  const auto eq = spec.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError("--set " + spec + ": expected KEY=VALUE with a dotted key, e.g. workspace.cell_m=0.25");
  const std::string key = spec.substr(0, eq);
  YAML::Node value;
  try {
    value = YAML::Load(spec.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    throw ConfigError("--set " + key + ": value is not valid YAML: " + e.msg);
  }
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) {
    if (p.empty()) throw ConfigError("--set " + key + ": empty component in the dotted key");
    parts.push_back(p);
  }
  YAML::Node cur = root;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const std::string& p = parts[i];
    const bool last = i + 1 == parts.size();
    if (cur.IsSequence()) {
      std::size_t idx = 0;
      try {
        idx = std::stoul(p);
      } catch (...) {
        throw ConfigError("--set " + key + ": '" + p + "' must be a list index");
      }
      if (idx >= cur.size())
        throw ConfigError("--set " + key + ": index " + p + " is past the end of the list (" +
                          std::to_string(cur.size()) + " items)");
      if (last) {
        cur[idx] = value;
      } else {
        YAML::Node next = cur[idx];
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
  }
  o.overridden.insert(key);
}

bool inside(const Scenario& s, const Point2& p) {
  return p[0] >= 0.0 && p[1] >= 0.0 && p[0] < s.workspace.width_m && p[1] < s.workspace.height_m;
}

std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

void validate(const Scenario& s, const Origins& o) {
  if (s.steps < 1) o.fail("steps", "must be at least 1 (got " + std::to_string(s.steps) + ")");
  const auto& w = s.workspace;
  if (!(w.cell_m > 0)) o.fail("workspace.cell_m", "must be > 0 (got " + num(w.cell_m) + ")");
  if (!(w.width_m > 0)) o.fail("workspace.width_m", "must be > 0 (got " + num(w.width_m) + ")");
  if (!(w.height_m > 0)) o.fail("workspace.height_m", "must be > 0 (got " + num(w.height_m) + ")");
  for (auto [key, len] : {std::pair<const char*, double>{"workspace.width_m", w.width_m},
                          {"workspace.height_m", w.height_m}}) {
    const double cells = len / w.cell_m;
    if (std::abs(cells - std::round(cells)) > 1e-6 * std::max(1.0, cells))
      o.fail(key, "must be a whole number of cells of cell_m " + num(w.cell_m) + " (got " + num(len) + ")");
    if (std::round(cells) > 65535)
      o.fail(key, "more than 65535 cells along one side (got " + num(std::round(cells)) + ")");
  }
  if (s.targets.density < 0 || s.targets.density > 1)
    o.fail("targets.density", "must be a probability in [0, 1] (got " + num(s.targets.density) + ")");
  for (std::size_t i = 0; i < s.targets.positions_m.size(); ++i)
    if (!inside(s, s.targets.positions_m[i]))
      o.fail("targets.positions_m." + std::to_string(i), "target outside the workspace");
  if (!(s.prior > 0 && s.prior < 1))
    o.fail("prior", "must be a probability in (0, 1) (got " + num(s.prior) + ")");
  if (s.robots.empty()) o.fail("robots", "at least one robot is needed");
  for (std::size_t i = 0; i < s.robots.size(); ++i)
    if (!inside(s, s.robots[i].start_m))
      o.fail("robots." + std::to_string(i) + ".start_m",
             "robot " + std::to_string(i) + " starts outside the workspace [0, " + num(w.width_m) + ") x [0, " +
                 num(w.height_m) + ")");
  if (s.robots.size() > 4096) o.fail("robots", "at most 4096 robots");
  if (!(s.motion.d_max_m >= w.cell_m))
    o.fail("motion.d_max_m", "must be at least one cell (" + num(w.cell_m) + " m), got " + num(s.motion.d_max_m));
  const auto& se = s.sensing;
  if (!(se.A > 0)) o.fail("sensing.A", "must be > 0 (got " + num(se.A) + ")");
  if (!(se.nu >= 0)) o.fail("sensing.nu", "must be >= 0 (got " + num(se.nu) + ")");
  if (!(se.epsilon > 0)) o.fail("sensing.epsilon", "must be > 0 (got " + num(se.epsilon) + ")");
  if (!(se.range_m > 0)) o.fail("sensing.range_m", "must be > 0 (got " + num(se.range_m) + ")");
  const auto& c = s.channel;
  if (!(c.xi_db >= 0)) o.fail("channel.xi_db", "must be >= 0 (got " + num(c.xi_db) + ")");
  if (!(c.beta_m > 0)) o.fail("channel.beta_m", "must be > 0 (got " + num(c.beta_m) + ")");
  if (!(c.omega_db > 0)) o.fail("channel.omega_db", "must be > 0 (got " + num(c.omega_db) + ")");
  if (!(c.min_distance_m > 0)) o.fail("channel.min_distance_m", "must be > 0 (got " + num(c.min_distance_m) + ")");
  const auto& a = s.assessment;
  if (a.prior_fraction < 0 || a.prior_fraction > 1)
    o.fail("assessment.prior_fraction", "must be a fraction in [0, 1] (got " + num(a.prior_fraction) + ")");
  if (a.neighbourhood < 1) o.fail("assessment.neighbourhood", "must be at least 1");
  if (a.max_trend_samples < 2) o.fail("assessment.max_trend_samples", "must be at least 2");
  if (const auto est = known_estimators(); std::find(est.begin(), est.end(), a.estimator) == est.end())
    o.fail("assessment.estimator", "unknown estimator '" + a.estimator + "' (known: ml, variogram)");
  const auto known = known_strategies();
  if (std::find(known.begin(), known.end(), s.planner.strategy) == known.end()) {
    std::string list;
    for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
    o.fail("planner.strategy", "unknown strategy '" + s.planner.strategy + "' (known: " + list + ")");
  }
  if (!(s.planner.lane_spacing_m >= 0)) o.fail("planner.lane_spacing_m", "must be >= 0");
  const HorizonConfig& h = s.planner.horizon;
  if (h.steps < 1 || h.steps > 16) o.fail("planner.horizon.steps", "must be in 1..16");
  if (h.beam_width < 1) o.fail("planner.horizon.beam_width", "must be >= 1");
  if (h.branching < 1) o.fail("planner.horizon.branching", "must be >= 1");
  if (!(h.connect_weight >= 0) || !std::isfinite(h.connect_weight))
    o.fail("planner.horizon.connect_weight", "must be finite and >= 0");
  if (!(h.final_weight >= 0) || !std::isfinite(h.final_weight))
    o.fail("planner.horizon.final_weight", "must be finite and >= 0");
  if (!(h.territory_weight >= 0 && h.territory_weight <= 1))
    o.fail("planner.horizon.territory_weight", "must be in [0, 1]");
}

}  // namespace

Scenario parse_scenario(const std::string& yaml_text, const std::string& origin,
                        const std::vector<std::string>& overrides) {
  Origins o;
  o.file = origin;
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::ParserException& e) {
    throw ConfigError(origin + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  if (!root || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(origin + ": expected a mapping of scenario keys at the top level");
  for (const auto& spec : overrides) apply_override(root, spec, o);
  Scenario s;
  Reader r(o);
  r.read(root, "", s);
  validate(s, o);
  return s;
}

Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the scenario file");
  std::stringstream ss;
  ss << in.rdbuf();
  Scenario s = parse_scenario(ss.str(), path, overrides);
  s.name = std::filesystem::path(path).stem().string();
  return s;
}

std::string to_yaml(const Scenario& s) {
  YAML::Emitter e;
  e.SetDoublePrecision(17);
  Writer w(e);
  w.write(s);
  return std::string(e.c_str()) + "\n";
}

}  // namespace cas
