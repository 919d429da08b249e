#include "cas/csv.hpp"

#include <cmath>
#include <filesystem>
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

// One line, at most kMaxCsvLine characters; false at the end of the input.
bool read_line(std::istream& in, std::string& line, const std::string& path, int lineno) {
  line.clear();
  if (!in.good()) return false;
  bool any = false;
  for (int ch; (ch = in.get()) != std::char_traits<char>::eof();) {
    any = true;
    if (ch == '\n') return true;
    if (line.size() >= kMaxCsvLine)
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": line longer than " +
                               std::to_string(kMaxCsvLine) + " characters: not a CSV file");
    line.push_back(static_cast<char>(ch));
  }
  return any;
}
}  // namespace

CsvTable read_numeric_csv(const std::string& path, const std::vector<std::string>& required) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw std::runtime_error(path + ": is a folder, not a CSV file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  return read_numeric_csv(in, path, required);
}

CsvTable read_numeric_csv(std::istream& in, const std::string& path, const std::vector<std::string>& required) {
  std::string line;
  int lineno = 1;
  if (!read_line(in, line, path, lineno)) throw std::runtime_error(path + ": empty file (expected a header line)");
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
  while (read_line(in, line, path, lineno + 1)) {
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
    if (t.rows.size() >= kMaxCsvRows)
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": more than " + std::to_string(kMaxCsvRows) +
                               " rows");
    t.rows.push_back(std::move(row));
    t.lines.push_back(lineno);
  }
  return t;
}

}  // namespace cas
