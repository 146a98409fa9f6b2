#pragma once
// Numeric tables from text files: CSV (commas) or whitespace-separated columns (TUM style), with
// an optional header line and '#' comment lines. Errors name the file, line and column.

#include <string>
#include <vector>

#include "omni/core/status.h"

namespace omni {

struct NumericTable {
  std::vector<std::string> header;         // Column names when the file had a header line.
  std::vector<std::vector<double>> rows;   // Every row has the same number of columns.
  std::vector<int> line_numbers;           // 1-based source line of each row.
};

struct NumericTableOptions {
  int expected_columns = 0;   // > 0: every row must have exactly this many columns.
  bool allow_header = true;   // A first non-comment line that is not numeric is a header.
};

// Splits on commas, or on whitespace when the line has no comma. "nan" parses as NaN.
Result<NumericTable> ReadNumericTable(const std::string& path, const NumericTableOptions& options);
// The same for text in memory; `name` stands for the file name in messages.
Result<NumericTable> ParseNumericTable(const std::string& text, const std::string& name,
                                       const NumericTableOptions& options);

}  // namespace omni
