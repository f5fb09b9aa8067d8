// SvgCanvas: text building of inline SVG charts; see svg_canvas.h.
#include "client/svg_canvas.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

namespace fabloc::cli {

std::string HtmlEscape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string ScaleColour(double t) {
  // Stops of a perceptually ordered scale, dark to light.
  static constexpr std::array<std::array<double, 3>, 5> kStops = {{
      {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}}};
  if (!std::isfinite(t)) t = 0.0;
  t = std::clamp(t, 0.0, 1.0) * (kStops.size() - 1);
  const size_t i = std::min<size_t>(static_cast<size_t>(t), kStops.size() - 2);
  const double f = t - static_cast<double>(i);
  char buf[8];
  int rgb[3];
  for (int c = 0; c < 3; ++c) rgb[c] = static_cast<int>(std::lround(kStops[i][c] + f * (kStops[i + 1][c] - kStops[i][c])));
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", rgb[0], rgb[1], rgb[2]);
  return buf;
}

std::string Num(double value, int digits) {
  if (!std::isfinite(value)) return "0";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, value);
  std::string s = buf;
  if (s.find('.') != std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
  }
  if (s == "-0") s = "0";
  return s;
}

SvgCanvas::SvgCanvas(int width, int height, double x0, double x1, double y0, double y1)
    : width_(width), height_(height), x0_(x0), x1_(x1 > x0 ? x1 : x0 + 1), y0_(y0), y1_(y1 > y0 ? y1 : y0 + 1) {}

double SvgCanvas::X(double x) const { return kLeft + (x - x0_) / (x1_ - x0_) * (width_ - kLeft - kRight); }
double SvgCanvas::Y(double y) const { return height_ - kBottom - (y - y0_) / (y1_ - y0_) * (height_ - kTop - kBottom); }

namespace {

// A "nice" tick step (1, 2 or 5 x 10^n) giving about `ticks` ticks over `span`.
double TickStep(double span, int ticks) {
  const double raw = span / std::max(1, ticks);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * magnitude >= raw) return m * magnitude;
  }
  return 10.0 * magnitude;
}

int DigitsFor(double step) { return step >= 1.0 ? 0 : static_cast<int>(std::ceil(-std::log10(step))); }

}  // namespace

void SvgCanvas::Axes(std::string_view x_label, std::string_view y_label, int ticks) {
  const double left = kLeft, bottom = height_ - kBottom, right = width_ - kRight, top = kTop;
  Raw("<rect x=\"" + Num(left) + "\" y=\"" + Num(top) + "\" width=\"" + Num(right - left) + "\" height=\"" +
      Num(bottom - top) + "\" fill=\"none\" stroke=\"#999\"/>");
  const double xs = TickStep(x1_ - x0_, ticks), ys = TickStep(y1_ - y0_, ticks);
  for (double v = std::ceil(x0_ / xs) * xs; v <= x1_ + 1e-9; v += xs) {
    const double px = X(v);
    Raw("<line x1=\"" + Num(px) + "\" y1=\"" + Num(bottom) + "\" x2=\"" + Num(px) + "\" y2=\"" + Num(bottom + 5) +
        "\" stroke=\"#666\"/>");
    TextPixels(px, bottom + 18, Num(v, DigitsFor(xs)), "text-anchor=\"middle\" class=\"tick\"");
  }
  for (double v = std::ceil(y0_ / ys) * ys; v <= y1_ + 1e-9; v += ys) {
    const double py = Y(v);
    Raw("<line x1=\"" + Num(left - 5) + "\" y1=\"" + Num(py) + "\" x2=\"" + Num(left) + "\" y2=\"" + Num(py) +
        "\" stroke=\"#666\"/>");
    TextPixels(left - 8, py + 4, Num(v, DigitsFor(ys)), "text-anchor=\"end\" class=\"tick\"");
  }
  TextPixels((left + right) / 2, height_ - 8, x_label, "text-anchor=\"middle\" class=\"axis\"");
  Raw("<text class=\"axis\" text-anchor=\"middle\" transform=\"translate(14 " + Num((top + bottom) / 2) +
      ") rotate(-90)\">" + HtmlEscape(y_label) + "</text>");
}

void SvgCanvas::Line(double xa, double ya, double xb, double yb, std::string_view stroke, double width,
                     std::string_view extra) {
  Append({"<line x1=\"", Num(X(xa)), "\" y1=\"", Num(Y(ya)), "\" x2=\"", Num(X(xb)), "\" y2=\"", Num(Y(yb)),
          "\" stroke=\"", stroke, "\" stroke-width=\"", Num(width, 2), "\" ", extra, "/>"});
}

void SvgCanvas::Circle(double x, double y, double radius_px, std::string_view fill, std::string_view extra) {
  Append({"<circle cx=\"", Num(X(x)), "\" cy=\"", Num(Y(y)), "\" r=\"", Num(radius_px, 2), "\" fill=\"", fill, "\" ",
          extra, "/>"});
}

void SvgCanvas::Rect(double xa, double ya, double xb, double yb, std::string_view fill, std::string_view extra,
                     std::string_view title) {
  const double left = std::min(X(xa), X(xb)), top = std::min(Y(ya), Y(yb));
  Append({"<rect x=\"", Num(left), "\" y=\"", Num(top), "\" width=\"", Num(std::abs(X(xb) - X(xa))), "\" height=\"",
          Num(std::abs(Y(yb) - Y(ya))), "\" fill=\"", fill, "\" ", extra});
  if (title.empty()) {
    Append({"/>"});
  } else {
    Append({"><title>", HtmlEscape(title), "</title></rect>"});
  }
}

void SvgCanvas::PolylinePixels(const std::string& points, std::string_view stroke, double width) {
  Append({"<polyline fill=\"none\" stroke=\"", stroke, "\" stroke-width=\"", Num(width, 2), "\" points=\"", points,
          "\"/>"});
}

void SvgCanvas::Text(double x, double y, std::string_view text, std::string_view extra) {
  TextPixels(X(x), Y(y), text, extra);
}

void SvgCanvas::TextPixels(double px, double py, std::string_view text, std::string_view extra) {
  Append({"<text x=\"", Num(px), "\" y=\"", Num(py), "\" ", extra, ">", HtmlEscape(text), "</text>"});
}

void SvgCanvas::Append(std::initializer_list<std::string_view> parts) {
  for (std::string_view part : parts) body_.append(part.data(), part.size());
}

std::string SvgCanvas::Finish(std::string_view aria_label) const {
  return "<svg role=\"img\" aria-label=\"" + HtmlEscape(aria_label) + "\" viewBox=\"0 0 " + std::to_string(width_) +
         " " + std::to_string(height_) + "\" width=\"" + std::to_string(width_) + "\" height=\"" +
         std::to_string(height_) + "\">" + body_ + "</svg>";
}

}  // namespace fabloc::cli
