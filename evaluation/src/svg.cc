#include "omni/evaluation/svg.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace omni::evaluation {
namespace {

struct Frame {
  Frame(double x0_, double x1_, double y0_, double y1_, int w_, int h_) : x0(x0_), x1(x1_), y0(y0_), y1(y1_), w(w_), h(h_) {}
  double x0, x1, y0, y1;  // Data range.
  double left = 64, right = 16, top = 32, bottom = 48;
  int w, h;
  double X(double x) const { return left + (x - x0) / (x1 - x0) * (w - left - right); }
  double Y(double y) const { return h - bottom - (y - y0) / (y1 - y0) * (h - top - bottom); }
};

// Round tick steps (1, 2, 5 x 10^k) for about `n` ticks.
double TickStep(double range, int n) {
  const double raw = range / n;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (raw <= m * mag) return m * mag;
  }
  return 10 * mag;
}

std::string Axes(const Frame& f, const PlotOptions& o) {
  std::string s = fmt::format(R"(<rect x="{:.1f}" y="{:.1f}" width="{:.1f}" height="{:.1f}" fill="none" stroke="#888"/>)",
                              f.left, f.top, f.w - f.left - f.right, f.h - f.top - f.bottom);
  const double sx = TickStep(f.x1 - f.x0, 6), sy = TickStep(f.y1 - f.y0, 5);
  for (double x = std::ceil(f.x0 / sx) * sx; x <= f.x1 + 1e-12; x += sx) {
    s += fmt::format(R"(<line x1="{0:.1f}" y1="{1:.1f}" x2="{0:.1f}" y2="{2:.1f}" stroke="#ddd"/>)", f.X(x), f.top, f.h - f.bottom);
    s += fmt::format(R"(<text x="{:.1f}" y="{:.1f}" font-size="11" text-anchor="middle">{:g}</text>)", f.X(x), f.h - f.bottom + 14, x);
  }
  for (double y = std::ceil(f.y0 / sy) * sy; y <= f.y1 + 1e-12; y += sy) {
    s += fmt::format(R"(<line x1="{0:.1f}" y1="{1:.1f}" x2="{2:.1f}" y2="{1:.1f}" stroke="#ddd"/>)", f.left, f.Y(y), f.w - f.right);
    s += fmt::format(R"(<text x="{:.1f}" y="{:.1f}" font-size="11" text-anchor="end">{:g}</text>)", f.left - 4, f.Y(y) + 4, y);
  }
  s += fmt::format(R"(<text x="{:.1f}" y="18" font-size="13" text-anchor="middle" font-weight="bold">{}</text>)", f.w / 2.0, HtmlEscape(o.title));
  s += fmt::format(R"(<text x="{:.1f}" y="{}" font-size="12" text-anchor="middle">{}</text>)", (f.left + f.w - f.right) / 2, f.h - 8, HtmlEscape(o.x_label));
  s += fmt::format(R"svg(<text x="14" y="{:.1f}" font-size="12" text-anchor="middle" transform="rotate(-90 14 {:.1f})">{}</text>)svg",
                   (f.top + f.h - f.bottom) / 2, (f.top + f.h - f.bottom) / 2, HtmlEscape(o.y_label));
  return s;
}

void Pad(double* lo, double* hi) {
  if (!(*hi > *lo)) {
    *lo -= 0.5;
    *hi += 0.5;
  }
  const double m = 0.04 * (*hi - *lo);
  *lo -= m;
  *hi += m;
}

}  // namespace

std::string HtmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string LinePlotSvg(const std::vector<Series>& series, const PlotOptions& o) {
  Frame f(std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
          std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(), o.width, o.height);
  for (const Series& s : series) {
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      f.x0 = std::min(f.x0, s.x[i]);
      f.x1 = std::max(f.x1, s.x[i]);
      f.y0 = std::min(f.y0, s.y[i]);
      f.y1 = std::max(f.y1, s.y[i]);
    }
  }
  if (!std::isfinite(f.x0)) {
    f.x0 = f.y0 = 0;
    f.x1 = f.y1 = 1;
  }
  Pad(&f.x0, &f.x1);
  Pad(&f.y0, &f.y1);
  if (o.equal_aspect) {
    const double px_w = f.w - f.left - f.right, px_h = f.h - f.top - f.bottom;
    const double scale = std::max((f.x1 - f.x0) / px_w, (f.y1 - f.y0) / px_h);
    const double cx = 0.5 * (f.x0 + f.x1), cy = 0.5 * (f.y0 + f.y1);
    f.x0 = cx - 0.5 * scale * px_w;
    f.x1 = cx + 0.5 * scale * px_w;
    f.y0 = cy - 0.5 * scale * px_h;
    f.y1 = cy + 0.5 * scale * px_h;
  }
  std::string s = fmt::format(R"(<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" viewBox="0 0 {} {}" font-family="sans-serif">)",
                              o.width, o.height, o.width, o.height);
  s += Axes(f, o);
  int legend_y = static_cast<int>(f.top) + 14;
  for (const Series& se : series) {
    if (se.points) {
      for (size_t i = 0; i < se.x.size(); ++i) {
        s += fmt::format(R"(<circle cx="{:.1f}" cy="{:.1f}" r="1.5" fill="{}"/>)", f.X(se.x[i]), f.Y(se.y[i]), se.color);
      }
    } else {
      // Decimate to at most ~2000 vertices: the chart stays small for 100k-pose trajectories.
      const size_t step = std::max<size_t>(1, se.x.size() / 2000);
      s += R"(<polyline fill="none" stroke-width="1.5" stroke=")" + se.color + R"(" points=")";
      for (size_t i = 0; i < se.x.size(); i += step) s += fmt::format("{:.1f},{:.1f} ", f.X(se.x[i]), f.Y(se.y[i]));
      s += "\"/>";
    }
    s += fmt::format(R"(<rect x="{:.1f}" y="{}" width="12" height="3" fill="{}"/><text x="{:.1f}" y="{}" font-size="11">{}</text>)",
                     f.w - f.right - 150, legend_y - 4, se.color, f.w - f.right - 134, legend_y, HtmlEscape(se.name));
    legend_y += 15;
  }
  return s + "</svg>";
}

std::string HistogramSvg(const std::vector<double>& values, int bins, const PlotOptions& o, const std::string& color) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  if (!std::isfinite(lo)) {
    lo = 0;
    hi = 1;
  }
  if (!(hi > lo)) hi = lo + 1;
  std::vector<int> counts(bins, 0);
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    counts[std::min(bins - 1, static_cast<int>((v - lo) / (hi - lo) * bins))]++;
  }
  Frame f(lo, hi, 0, static_cast<double>(*std::max_element(counts.begin(), counts.end())) * 1.08 + 1, o.width, o.height);
  std::string s = fmt::format(R"(<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" viewBox="0 0 {} {}" font-family="sans-serif">)",
                              o.width, o.height, o.width, o.height);
  s += Axes(f, o);
  for (int b = 0; b < bins; ++b) {
    const double x0 = lo + (hi - lo) * b / bins, x1 = lo + (hi - lo) * (b + 1) / bins;
    s += fmt::format(R"(<rect x="{:.1f}" y="{:.1f}" width="{:.1f}" height="{:.1f}" fill="{}"/>)", f.X(x0), f.Y(counts[b]),
                     std::max(0.5, f.X(x1) - f.X(x0) - 1), f.Y(0) - f.Y(counts[b]), color);
  }
  return s + "</svg>";
}

}  // namespace omni::evaluation
