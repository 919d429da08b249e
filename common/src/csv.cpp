#include "cas/csv.hpp"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace cas {
namespace {
std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::stringstream ss(line);
  while (std::getline(ss, field, ',')) {
    const auto b = field.find_first_not_of(" \t\r"), e = field.find_last_not_of(" \t\r");
    out.push_back(b == std::string::npos ? "" : field.substr(b, e - b + 1));
  }
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}
}  // namespace

CsvTable read_numeric_csv(const std::string& path, const std::vector<std::string>& required) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::string line;
  int lineno = 0;
  if (!std::getline(in, line)) throw std::runtime_error(path + ": empty file (expected a header line)");
  ++lineno;
  const auto header = split(line);
  std::vector<std::size_t> idx;
  for (const auto& name : required) {
    std::size_t k = 0;
    while (k < header.size() && header[k] != name) ++k;
    if (k == header.size()) {
      std::string want;
      for (const auto& r : required) want += (want.empty() ? "" : ",") + r;
      throw std::runtime_error(path + ":1: missing column '" + name + "' (the header must contain " + want + ")");
    }
    idx.push_back(k);
  }
  CsvTable t;
  t.header = required;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto f = split(line);
    std::vector<double> row;
    for (std::size_t j = 0; j < idx.size(); ++j) {
      if (idx[j] >= f.size())
        throw std::runtime_error(path + ":" + std::to_string(lineno) + ": missing field '" + required[j] + "'");
      const std::string& s = f[idx[j]];
      std::size_t used = 0;
      double v = 0;
      try {
        v = std::stod(s, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != s.size() || s.empty() || !std::isfinite(v))
        throw std::runtime_error(path + ":" + std::to_string(lineno) + ": field '" + required[j] + "' is not a finite number: '" + s + "'");
      row.push_back(v);
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

}  // namespace cas
