// Minimal reading of numeric CSV files with a required header, for the
// channel tools. Errors name the file, line and column.
#pragma once

#include <string>
#include <vector>

namespace cas {

struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
};

// Reads a CSV whose header contains every name in `required` (in any order,
// other columns ignored). Returns the columns in the order of `required`.
// Throws std::runtime_error naming file:line for a missing column, a short row
// or a field that is not a finite number.
CsvTable read_numeric_csv(const std::string& path, const std::vector<std::string>& required);

}  // namespace cas
