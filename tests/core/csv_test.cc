#include "omni/core/csv.h"

#include <gtest/gtest.h>

#include <cmath>

namespace omni {
namespace {

TEST(NumericTable, CsvWithHeaderAndComments) {
  auto t = ParseNumericTable("x,y,z\n# comment\n1,2,3\n\n4.5, -6 ,7e-3\n", "pts.csv", {3, true});
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(t->header, (std::vector<std::string>{"x", "y", "z"}));
  ASSERT_EQ(t->rows.size(), 2u);
  EXPECT_EQ(t->rows[1][2], 7e-3);
  EXPECT_EQ(t->line_numbers[1], 5);
}

TEST(NumericTable, WhitespaceAndNan) {
  auto t = ParseNumericTable("1 2 nan\n3\t4 5\n", "x.txt", {0, false});
  ASSERT_TRUE(t.ok());
  EXPECT_TRUE(std::isnan(t->rows[0][2]));
}

TEST(NumericTable, ErrorsNameLineAndColumn) {
  auto bad_cell = ParseNumericTable("x,y,z\n1,2,3\n1,oops,3\n", "pts.csv", {3, true});
  ASSERT_FALSE(bad_cell.ok());
  EXPECT_NE(bad_cell.status().message().find("pts.csv:3: column 2: 'oops'"), std::string::npos)
      << bad_cell.status().message();
  auto bad_count = ParseNumericTable("1,2,3\n1,2\n", "pts.csv", {3, true});
  ASSERT_FALSE(bad_count.ok());
  EXPECT_NE(bad_count.status().message().find("pts.csv:2: expected 3 columns, got 2"), std::string::npos);
  auto header_late = ParseNumericTable("1,2,3\nx,y,z\n", "pts.csv", {3, true});
  EXPECT_FALSE(header_late.ok());
  auto empty_cell = ParseNumericTable("1,,3\n", "pts.csv", {3, false});
  EXPECT_FALSE(empty_cell.ok());
}

}  // namespace
}  // namespace omni
