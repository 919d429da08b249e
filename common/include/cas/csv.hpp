// Minimal reading of numeric CSV files with a required header, for the
// channel tools. Errors name the file, line and column.
#pragma once

#include <cstddef>
#include <istream>
#include <string>
#include <vector>

namespace cas {

struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  std::vector<int> lines;  // the file line of each row (1-based), for messages
};

// Reading is bounded: a line longer than kMaxCsvLine characters or more than
// kMaxCsvRows rows is an error (so /dev/zero or a binary file cannot exhaust
// the memory).
constexpr std::size_t kMaxCsvLine = 65536;
constexpr std::size_t kMaxCsvRows = 10000000;

// Reads a CSV whose header contains every name in `required` (in any order,
// other columns ignored). Returns the columns in the order of `required`.
// Throws std::runtime_error naming file:line for a missing column, a short row
// or a field that is not a finite number, and for a file beyond the bounds.
CsvTable read_numeric_csv(const std::string& path, const std::vector<std::string>& required);
// The same from a stream (`name` stands for the file in messages).
CsvTable read_numeric_csv(std::istream& in, const std::string& name, const std::vector<std::string>& required);

}  // namespace cas
