#include "omni/calibration/target_print.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace omni::calibration {

Result<std::vector<TargetRect>> TargetRectangles(const CalibrationTarget& t) {
  OMNI_ASSIGN_OR_RETURN(const TargetLayout layout, LayOutTarget(t));
  std::vector<TargetRect> rects;
  for (const TargetLayout::Tag& g : layout.tags) {
    const double cell = t.tag_size_m / g.cells;
    for (int row = 0; row < g.cells; ++row) {
      const uint8_t* bits = g.bits.data() + row * g.cells;
      const double top = g.origin.y() + t.tag_size_m - row * cell;  // Row 0 is the tag's top (target +y).
      for (int col = 0; col < g.cells;) {
        if (bits[col] != 0) {
          ++col;
          continue;
        }
        int end = col;
        while (end < g.cells && bits[end] == 0) ++end;
        rects.push_back({g.origin.x() + col * cell, top - cell, g.origin.x() + end * cell, top});
        col = end;
      }
    }
  }
  rects.insert(rects.end(), layout.squares.begin(), layout.squares.end());
  return rects;
}

namespace {

constexpr double kCaptionM = 0.012;  // Room for the caption line below the margin.

std::string Caption(const CalibrationTarget& t) {
  const std::string what =
      t.type == TargetType::kAprilGrid
          ? fmt::format("OmniKit / Kalibr aprilgrid {}x{} (36h11), tagSize {:.4g} m, tagSpacing {:.4g}", t.tag_cols, t.tag_rows, t.tag_size_m, t.tag_spacing)
          : fmt::format("OmniKit / Kalibr checkerboard {}x{} inner corners, {:.4g} x {:.4g} m squares", t.rows, t.cols, t.row_spacing_m, t.col_spacing_m);
  const double check_mm = 1e3 * (t.type == TargetType::kAprilGrid ? t.tag_size_m : t.col_spacing_m);
  return fmt::format("{}. Print at 100% (no fit to page); check: a {} measures {:.1f} mm.", what,
                     t.type == TargetType::kAprilGrid ? "tag's black edge" : "square", check_mm);
}

}  // namespace

Result<TargetPage> TargetPageOf(const CalibrationTarget& t, double margin_m) {
  if (!(margin_m >= 0 && margin_m < 1)) return InvalidArgumentError(fmt::format("target margin {} m: 0..1", margin_m));
  OMNI_ASSIGN_OR_RETURN(const std::vector<TargetRect> rects, TargetRectangles(t));
  TargetPage p;
  p.x0 = p.y0 = 1e9;
  p.x1 = p.y1 = -1e9;
  for (const TargetRect& r : rects) {
    p.x0 = std::min(p.x0, r.x0);
    p.y0 = std::min(p.y0, r.y0);
    p.x1 = std::max(p.x1, r.x1);
    p.y1 = std::max(p.y1, r.y1);
  }
  p.x0 -= margin_m;
  p.x1 += margin_m;
  p.y1 += margin_m;
  p.y0 -= margin_m + kCaptionM;
  p.caption = Caption(t);
  return p;
}

Result<std::string> TargetSvg(const CalibrationTarget& t, double margin_m) {
  OMNI_ASSIGN_OR_RETURN(const TargetPage page, TargetPageOf(t, margin_m));
  OMNI_ASSIGN_OR_RETURN(const std::vector<TargetRect> rects, TargetRectangles(t));
  const double w = 1e3 * (page.x1 - page.x0), h = 1e3 * (page.y1 - page.y0);
  // Millimetres, y down from the page's top.
  std::string s = fmt::format(
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.4f}mm\" height=\"{:.4f}mm\" viewBox=\"0 0 "
      "{:.4f} {:.4f}\">\n<rect x=\"0\" y=\"0\" width=\"{:.4f}\" height=\"{:.4f}\" fill=\"#ffffff\"/>\n<g fill=\"#000000\" shape-rendering=\"crispEdges\">\n",
      w, h, w, h, w, h);
  for (const TargetRect& r : rects) {
    s += fmt::format("<rect x=\"{:.4f}\" y=\"{:.4f}\" width=\"{:.4f}\" height=\"{:.4f}\"/>\n", 1e3 * (r.x0 - page.x0), 1e3 * (page.y1 - r.y1),
                     1e3 * (r.x1 - r.x0), 1e3 * (r.y1 - r.y0));
  }
  std::string caption;
  for (char c : page.caption) caption += c == '<' ? std::string("&lt;") : c == '&' ? std::string("&amp;") : std::string(1, c);
  s += fmt::format("</g>\n<text x=\"{:.4f}\" y=\"{:.4f}\" font-family=\"sans-serif\" font-size=\"3\">{}</text>\n</svg>\n", 1e3 * margin_m,
                   h - 1e3 * kCaptionM / 3, caption);
  return s;
}

Result<std::string> TargetPdf(const CalibrationTarget& t, double margin_m) {
  OMNI_ASSIGN_OR_RETURN(const TargetPage page, TargetPageOf(t, margin_m));
  OMNI_ASSIGN_OR_RETURN(const std::vector<TargetRect> rects, TargetRectangles(t));
  constexpr double kPtPerM = 72.0 / 0.0254;
  const double w = kPtPerM * (page.x1 - page.x0), h = kPtPerM * (page.y1 - page.y0);
  // PDF's user space: points, y up from the page's bottom: the target frame shifted.
  std::string content = "0 g\n";
  for (const TargetRect& r : rects) {
    content += fmt::format("{:.3f} {:.3f} {:.3f} {:.3f} re\n", kPtPerM * (r.x0 - page.x0), kPtPerM * (r.y0 - page.y0), kPtPerM * (r.x1 - r.x0),
                           kPtPerM * (r.y1 - r.y0));
  }
  content += "f\n";
  std::string caption;
  for (char c : page.caption) {
    if (c == '(' || c == ')' || c == '\\') caption += '\\';
    caption += c;
  }
  content += fmt::format("BT /F1 8 Tf {:.3f} {:.3f} Td ({}) Tj ET\n", kPtPerM * margin_m, kPtPerM * kCaptionM / 3, caption);
  const std::string objects[] = {
      "<< /Type /Catalog /Pages 2 0 R >>",
      "<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
      fmt::format("<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {:.3f} {:.3f}] /Contents 4 0 R /Resources << /Font << /F1 5 0 R >> >> >>", w, h),
      fmt::format("<< /Length {} >>\nstream\n{}endstream", content.size(), content),
      "<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica >>",
  };
  std::string pdf = "%PDF-1.4\n%\xe2\xe3\xcf\xd3\n";
  std::vector<size_t> offsets;
  for (size_t i = 0; i < std::size(objects); ++i) {
    offsets.push_back(pdf.size());
    pdf += fmt::format("{} 0 obj\n{}\nendobj\n", i + 1, objects[i]);
  }
  const size_t xref = pdf.size();
  pdf += fmt::format("xref\n0 {}\n0000000000 65535 f \n", std::size(objects) + 1);
  for (size_t o : offsets) pdf += fmt::format("{:010d} 00000 n \n", o);
  pdf += fmt::format("trailer\n<< /Size {} /Root 1 0 R >>\nstartxref\n{}\n%%EOF\n", std::size(objects) + 1, xref);
  return pdf;
}

}  // namespace omni::calibration
