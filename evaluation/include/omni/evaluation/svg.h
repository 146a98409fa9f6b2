#pragma once
// Minimal SVG charts for self-contained HTML reports: line/scatter plots with axes and a legend,
// and histograms. Output is one <svg> element (inline in HTML, no scripts, no external files).

#include <string>
#include <vector>

namespace omni::evaluation {

struct Series {
  std::string name;
  std::string color;  // CSS colour.
  std::vector<double> x, y;
  bool points = false;  // Dots instead of a polyline.
};

struct PlotOptions {
  int width = 640;
  int height = 400;
  std::string title, x_label, y_label;
  bool equal_aspect = false;  // Same scale on both axes (top views).
};

std::string LinePlotSvg(const std::vector<Series>& series, const PlotOptions& options);
// Histogram of values in `bins` equal bins from min to max.
std::string HistogramSvg(const std::vector<double>& values, int bins, const PlotOptions& options,
                         const std::string& color = "#4a7fb5");

// Escapes &, <, > and quotes for HTML text and attributes.
std::string HtmlEscape(const std::string& s);

}  // namespace omni::evaluation
