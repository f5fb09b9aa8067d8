// SvgCanvas: builds one inline SVG figure as text, in data coordinates mapped onto a pixel frame
// with margins for axes. The eval report (eval_report.cc) draws every chart with it, so the page
// needs no script, font or image from anywhere.
#pragma once

#include <initializer_list>
#include <string>
#include <string_view>

namespace fabloc::cli {

// `text` with &, <, >, " and ' escaped for HTML or SVG.
std::string HtmlEscape(std::string_view text);

// "#rrggbb" of a sequential colour scale (dark blue -> teal -> yellow) at t in [0, 1] (clamped).
std::string ScaleColour(double t);

class SvgCanvas {
 public:
  // A width x height pixel figure whose plot area spans data [x0, x1] x [y0, y1] (y up) inside
  // the margins.
  SvgCanvas(int width, int height, double x0, double x1, double y0, double y1);

  double X(double x) const;  // data -> pixels
  double Y(double y) const;

  // Axes with about `ticks` ticks each, labelled with units.
  void Axes(std::string_view x_label, std::string_view y_label, int ticks = 6);
  void Line(double xa, double ya, double xb, double yb, std::string_view stroke, double width,
            std::string_view extra = "");
  void Circle(double x, double y, double radius_px, std::string_view fill, std::string_view extra = "");
  // A rectangle; a non-empty `title` becomes its hover tooltip.
  void Rect(double xa, double ya, double xb, double yb, std::string_view fill, std::string_view extra = "",
            std::string_view title = "");
  // A polyline through `points` ("x,y x,y ..." already in pixels).
  void PolylinePixels(const std::string& points, std::string_view stroke, double width);
  void Text(double x, double y, std::string_view text, std::string_view extra = "");
  void TextPixels(double px, double py, std::string_view text, std::string_view extra = "");
  // Raw SVG markup, for what the helpers above do not cover.
  void Raw(std::string_view markup) { body_ += markup; }

  std::string Finish(std::string_view aria_label) const;

  static constexpr double kLeft = 64, kRight = 16, kTop = 14, kBottom = 44;

 private:
  // Appends the pieces to the figure (temporaries live until the end of the full expression).
  void Append(std::initializer_list<std::string_view> parts);

  int width_, height_;
  double x0_, x1_, y0_, y1_;
  std::string body_;
};

// A number for SVG coordinates or a table cell: `digits` decimals, no trailing noise.
std::string Num(double value, int digits = 1);

}  // namespace fabloc::cli
