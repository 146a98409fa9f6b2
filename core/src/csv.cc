#include "omni/core/csv.h"

#include <fmt/format.h>

#include <cerrno>
#include <cstdlib>
#include <sstream>

#include "omni/core/file_util.h"

namespace omni {
namespace {

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> out;
  if (line.find(',') != std::string::npos) {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) out.push_back(Trim(cell));
    if (!line.empty() && line.back() == ',') out.push_back("");
  } else {
    std::stringstream ss(line);
    std::string cell;
    while (ss >> cell) out.push_back(cell);
  }
  return out;
}

bool ParseDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  errno = 0;
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && errno != ERANGE;
}

}  // namespace

Result<NumericTable> ParseNumericTable(const std::string& text, const std::string& name,
                                       const NumericTableOptions& options) {
  NumericTable table;
  std::stringstream ss(text);
  std::string raw;
  int line_no = 0;
  bool first = true;
  size_t columns = options.expected_columns > 0 ? static_cast<size_t>(options.expected_columns) : 0;
  while (std::getline(ss, raw)) {
    ++line_no;
    const std::string line = Trim(raw);
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> fields = SplitFields(line);
    std::vector<double> row(fields.size());
    size_t bad = fields.size();
    for (size_t i = 0; i < fields.size(); ++i) {
      if (!ParseDouble(fields[i], &row[i])) {
        bad = i;
        break;
      }
    }
    if (bad != fields.size()) {
      if (first && options.allow_header) {
        table.header = fields;
        first = false;
        continue;
      }
      return ParseError(fmt::format("{}:{}: column {}: '{}' is not a number", name, line_no, bad + 1, fields[bad]));
    }
    first = false;
    if (columns == 0) columns = row.size();
    if (row.size() != columns) {
      return ParseError(fmt::format("{}:{}: expected {} columns, got {}", name, line_no, columns, row.size()));
    }
    table.rows.push_back(std::move(row));
    table.line_numbers.push_back(line_no);
  }
  return table;
}

Result<NumericTable> ReadNumericTable(const std::string& path, const NumericTableOptions& options) {
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseNumericTable(text, path, options);
}

}  // namespace omni
