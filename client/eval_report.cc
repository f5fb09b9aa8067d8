// The HTML and CSV report of `fabloc eval --report`; see eval_report.h.
#include "client/eval_report.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <system_error>
#include <utility>

#include "client/svg_canvas.h"

namespace fabloc::cli {
namespace {

constexpr const char* kMethodColours[] = {"#1f5fa8", "#c0392b", "#2e8b57"};
constexpr const char* kWrongFloorColour = "#e67e22";
constexpr const char* kWrongBuildingColour = "#8e1b8e";
constexpr const char* kPlaceColour = "#b8b8b8";

const char* MethodColour(size_t run) { return kMethodColours[run % std::size(kMethodColours)]; }

// Nearest-rank percentile of sorted values, as EvalMetrics counts p75.
double SortedPercentile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return 0.0;
  const double rank = std::ceil(q * static_cast<double>(sorted.size())) - 1.0;
  return sorted[static_cast<size_t>(std::clamp(rank, 0.0, static_cast<double>(sorted.size() - 1)))];
}

std::vector<double> SortedErrors(const MethodRun& run) {
  std::vector<double> errors;
  errors.reserve(run.predictions.size());
  for (const ScanPrediction& p : run.predictions) errors.push_back(p.error_m);
  std::sort(errors.begin(), errors.end());
  return errors;
}

std::string JsonCell(const nlohmann::json& value) {
  if (value.is_number_integer() || value.is_number_unsigned()) return value.dump();
  if (value.is_number()) {
    const double v = value.get<double>();
    return Num(v, std::abs(v) >= 100 ? 1 : (std::abs(v) >= 1 ? 3 : 5));
  }
  if (value.is_string()) return HtmlEscape(value.get<std::string>());
  return HtmlEscape(value.dump());
}

std::string SummaryTable(const EvalReportInput& input) {
  std::vector<std::string> keys;
  std::set<std::string> seen;
  for (const MethodRun& run : input.runs) {
    for (const auto& [key, value] : run.summary.items()) {
      if (seen.insert(key).second) keys.push_back(key);
    }
  }
  std::string html = "<table class=\"summary\"><thead><tr><th>key</th>";
  for (const MethodRun& run : input.runs) html += "<th>" + HtmlEscape(run.method) + "</th>";
  html += "</tr></thead><tbody>";
  for (const std::string& key : keys) {
    html += "<tr><td><code>" + HtmlEscape(key) + "</code></td>";
    for (const MethodRun& run : input.runs) {
      html += "<td>" + (run.summary.contains(key) ? JsonCell(run.summary[key]) : std::string("&ndash;")) + "</td>";
    }
    html += "</tr>";
  }
  return html + "</tbody></table>";
}

std::string ErrorCdf(const EvalReportInput& input) {
  double x_max = 1.0;
  std::vector<std::vector<double>> sorted;
  for (const MethodRun& run : input.runs) {
    sorted.push_back(SortedErrors(run));
    x_max = std::max(x_max, SortedPercentile(sorted.back(), 0.99));
  }
  x_max = std::ceil(x_max / 5.0) * 5.0;
  SvgCanvas svg(760, 380, 0.0, x_max, 0.0, 1.0);
  svg.Axes("2D error (m)", "fraction of test scans with a smaller error");
  for (double q : {0.5, 0.75, 0.95}) svg.Line(0, q, x_max, q, "#e4e4e4", 1, "stroke-dasharray=\"3 3\"");
  std::string legend;
  for (size_t r = 0; r < sorted.size(); ++r) {
    const std::vector<double>& errors = sorted[r];
    if (errors.empty()) continue;
    const size_t stride = std::max<size_t>(1, errors.size() / 900);
    std::string points = Num(svg.X(0)) + "," + Num(svg.Y(0));
    for (size_t i = 0; i < errors.size(); i += stride) {
      const double e = std::min(errors[i], x_max);
      points += " " + Num(svg.X(e)) + "," + Num(svg.Y(static_cast<double>(i) / errors.size()));
      points += " " + Num(svg.X(e)) + "," + Num(svg.Y(static_cast<double>(std::min(i + stride, errors.size())) / errors.size()));
    }
    svg.PolylinePixels(points, MethodColour(r), 2);
    for (double q : {0.5, 0.75, 0.95}) {
      const double v = SortedPercentile(errors, q);
      svg.Line(v, 0, v, q, MethodColour(r), 1, "stroke-dasharray=\"4 3\" opacity=\"0.7\"");
      svg.Circle(v, q, 4, MethodColour(r), "stroke=\"#fff\"");
      const std::string label = "p" + std::to_string(static_cast<int>(q * 100)) + " " + Num(v, 1) + " m";
      svg.TextPixels(svg.X(v) + 6, svg.Y(q) + 14 + 13 * static_cast<double>(r), label,
                     "class=\"mark\" fill=\"" + std::string(MethodColour(r)) + "\"");
    }
    legend += "<span class=\"key\" style=\"--c:" + std::string(MethodColour(r)) + "\">" +
              HtmlEscape(input.runs[r].method) + "</span>";
  }
  return "<div class=\"legend\">" + legend + "</div>" + svg.Finish("error CDF");
}

std::string Calibration(const EvalReportInput& input) {
  const MethodRun& run = input.runs.front();
  std::vector<const ScanPrediction*> with_radius;
  for (const ScanPrediction& p : run.predictions) {
    if (p.answered && p.accuracy_m > 0.0 && std::isfinite(p.accuracy_m)) with_radius.push_back(&p);
  }
  if (with_radius.empty()) {
    return "<p class=\"note\">No answer of <code>" + HtmlEscape(run.method) +
           "</code> carries an <code>accuracy_m</code> radius, so there is nothing to calibrate.</p>";
  }
  std::sort(with_radius.begin(), with_radius.end(),
            [](const ScanPrediction* a, const ScanPrediction* b) { return a->accuracy_m < b->accuracy_m; });
  size_t covered = 0;
  for (const ScanPrediction* p : with_radius) covered += p->error_m <= p->accuracy_m;
  const double overall = static_cast<double>(covered) / with_radius.size();
  constexpr int kBins = 10;
  SvgCanvas svg(760, 300, 0.0, kBins, 0.0, 1.0);
  svg.Axes("accuracy_m decile (smallest radii left)", "coverage: error <= accuracy_m", kBins);
  std::string rows;
  for (int b = 0; b < kBins; ++b) {
    const size_t lo = with_radius.size() * b / kBins, hi = with_radius.size() * (b + 1) / kBins;
    if (hi <= lo) continue;
    size_t in = 0;
    std::vector<double> errors;
    double radius_sum = 0.0;
    for (size_t i = lo; i < hi; ++i) {
      in += with_radius[i]->error_m <= with_radius[i]->accuracy_m;
      errors.push_back(with_radius[i]->error_m);
      radius_sum += with_radius[i]->accuracy_m;
    }
    std::sort(errors.begin(), errors.end());
    const double coverage = static_cast<double>(in) / (hi - lo);
    svg.Rect(b + 0.12, 0, b + 0.88, coverage, MethodColour(0), "opacity=\"0.8\"");
    svg.Text(b + 0.5, coverage, Num(coverage * 100, 0) + "%", "text-anchor=\"middle\" dy=\"-4\" class=\"mark\"");
    rows += "<tr><td>" + std::to_string(b * 10) + "&ndash;" + std::to_string((b + 1) * 10) + "%</td><td>" +
            Num(with_radius[lo]->accuracy_m, 1) + "&ndash;" + Num(with_radius[hi - 1]->accuracy_m, 1) + "</td><td>" +
            Num(radius_sum / (hi - lo), 1) + "</td><td>" + Num(SortedPercentile(errors, 0.5), 1) + "</td><td>" +
            std::to_string(hi - lo) + "</td><td>" + Num(coverage * 100, 1) + "%</td></tr>";
  }
  svg.Line(0, overall, kBins, overall, "#333", 1, "stroke-dasharray=\"5 4\"");
  svg.Text(kBins, overall, "all: " + Num(overall * 100, 1) + "%", "text-anchor=\"end\" dy=\"-5\" class=\"mark\"");
  return "<p>" + std::to_string(with_radius.size()) + " answers with a radius; " + Num(overall * 100, 1) +
         "% of them are within their <code>accuracy_m</code> of the truth. By decile of the radius:</p>" +
         svg.Finish("coverage of accuracy_m by radius decile") +
         "<table><thead><tr><th>radius quantile</th><th>accuracy_m range (m)</th><th>mean radius (m)</th>"
         "<th>median error (m)</th><th>scans</th><th>coverage</th></tr></thead><tbody>" +
         rows + "</tbody></table>";
}

std::string TuningSurface(const EvalReportInput& input) {
  if (input.tuning_surface.empty()) {
    return "<p class=\"note\">The detector was given (PzGe " + Num(input.chosen.pzge, 4) + ", PzGne " +
           Num(input.chosen.pzgne, 5) + "), not tuned: there is no surface.</p>";
  }
  std::vector<TuningPoint> points = input.tuning_surface;
  std::stable_sort(points.begin(), points.end(),
                   [](const TuningPoint& a, const TuningPoint& b) { return a.spacing > b.spacing; });
  double lo = 1.0, hi = 0.0;
  double x0 = -0.01, x1 = -0.01, y0 = -2.0, y1 = -2.0;
  for (const TuningPoint& p : points) {
    lo = std::min(lo, p.score);
    hi = std::max(hi, p.score);
    x0 = std::min(x0, p.ln_pzge - p.spacing / 2);
    x1 = std::max(x1, p.ln_pzge + p.spacing / 2);
    y0 = std::min(y0, p.ln_pzgne - p.spacing / 2);
    y1 = std::max(y1, p.ln_pzgne + p.spacing / 2);
  }
  SvgCanvas svg(760, 460, x0, x1, y0, y1);
  for (const TuningPoint& p : points) {
    const double t = hi > lo ? (p.score - lo) / (hi - lo) : 1.0;
    const double h = p.spacing / 2;
    svg.Rect(p.ln_pzge - h, p.ln_pzgne - h, p.ln_pzge + h, p.ln_pzgne + h, ScaleColour(t), "",
             "ln PzGe " + Num(p.ln_pzge, 2) + ", ln PzGne " + Num(p.ln_pzgne, 2) + ": score " + Num(p.score, 4) +
                 ", e_d " + Num(p.e_d_m, 2) + " m");
  }
  svg.Axes("ln PzGe", "ln PzGne");
  const double cx = std::log(input.chosen.pzge), cy = std::log(input.chosen.pzgne);
  svg.Circle(cx, cy, 9, "none", "stroke=\"#fff\" stroke-width=\"3\"");
  svg.Circle(cx, cy, 9, "none", "stroke=\"#d00\" stroke-width=\"1.5\"");
  // The label goes on the side with room: the best setting often sits at the grid's edge.
  const bool near_right = svg.X(cx) > 760 - SvgCanvas::kRight - 70;
  svg.Text(cx, cy, "chosen", near_right ? "dx=\"-13\" dy=\"4\" text-anchor=\"end\" class=\"mark chosen\""
                                        : "dx=\"13\" dy=\"4\" class=\"mark chosen\"");
  std::string legend = "<div class=\"scale\"><span>" + Num(lo, 3) + "</span>";
  for (int i = 0; i <= 10; ++i) legend += "<i style=\"background:" + ScaleColour(i / 10.0) + "\"></i>";
  legend += "<span>" + Num(hi, 3) + "</span> score (building and floor right, FAB-MAP's own answer)</div>";
  return "<p>" + std::to_string(input.tuning_surface.size()) +
         " detector settings scored on held-out training users; the chosen one (PzGe " + Num(input.chosen.pzge, 4) +
         ", PzGne " + Num(input.chosen.pzgne, 5) +
         ") is circled. Finer cells are the refinement passes of the coarse-to-fine search.</p>" + legend +
         svg.Finish("tuning surface");
}

std::string ConfusionMatrices(const MethodRun& run) {
  std::map<int32_t, std::map<int32_t, std::map<int32_t, size_t>>> counts;  // building, truth, answer
  std::map<int32_t, std::set<int32_t>> floors;  // columns: every floor answered or true
  constexpr int32_t kOtherBuilding = INT32_MIN;
  for (const ScanPrediction& p : run.predictions) {
    const int32_t answered = p.answer.building == p.truth.building ? p.answer.floor : kOtherBuilding;
    ++counts[p.truth.building][p.truth.floor][answered];
    floors[p.truth.building].insert(p.truth.floor);
    if (answered != kOtherBuilding) floors[p.truth.building].insert(answered);
  }
  std::string html = "<div class=\"matrices\">";
  for (const auto& [building, rows] : counts) {
    bool any_other = false;
    for (const auto& [truth, answers] : rows) any_other |= answers.count(kOtherBuilding) > 0;
    html += "<table class=\"confusion\"><caption>building " + std::to_string(building) +
            "</caption><thead><tr><th>truth \\ answer</th>";
    for (int32_t f : floors[building]) html += "<th>floor " + std::to_string(f) + "</th>";
    if (any_other) html += "<th>other building</th>";
    html += "</tr></thead><tbody>";
    for (const auto& [truth, answers] : rows) {
      auto row_it = rows.find(truth);
      size_t total = 0;
      if (row_it != rows.end()) for (const auto& [a, n] : row_it->second) total += n;
      html += "<tr><th>floor " + std::to_string(truth) + "</th>";
      auto cell = [&](int32_t answer) {
        size_t n = 0;
        if (row_it != rows.end()) {
          auto it = row_it->second.find(answer);
          if (it != row_it->second.end()) n = it->second;
        }
        const double share = total ? static_cast<double>(n) / total : 0.0;
        const bool right = answer == truth;
        char style[96];
        std::snprintf(style, sizeof style, "background:rgba(%s,%.3f)", right ? "31,95,168" : "192,57,43",
                      n ? 0.12 + 0.75 * share : 0.0);
        html += "<td style=\"" + std::string(style) + "\">" + (n ? std::to_string(n) : "") + "</td>";
      };
      for (int32_t f : floors[building]) cell(f);
      if (any_other) cell(kOtherBuilding);
      html += "</tr>";
    }
    html += "</tbody></table>";
  }
  return html + "</div>";
}

// The SVG "x" at a pixel position, for answers on the wrong floor or in the wrong building.
std::string Cross(double px, double py, const char* colour) {
  const std::string a = Num(px - 4), b = Num(px + 4), c = Num(py - 4), d = Num(py + 4);
  return "<path d=\"M" + a + " " + c + "L" + b + " " + d + "M" + a + " " + d + "L" + b + " " + c + "\" stroke=\"" +
         colour + "\" stroke-width=\"2\"/>";
}

std::string AssignmentMaps(const EvalReportInput& input) {
  const MethodRun& run = input.runs.front();
  std::vector<double> errors = SortedErrors(run);
  const double error_scale = std::max(1.0, SortedPercentile(errors, 0.95));
  struct Bounds {
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    void Add(const Location& l) {
      x0 = std::min(x0, l.x), x1 = std::max(x1, l.x), y0 = std::min(y0, l.y), y1 = std::max(y1, l.y);
    }
  };
  std::map<int32_t, Bounds> bounds;
  std::map<std::pair<int32_t, int32_t>, std::vector<const ScanPrediction*>> by_floor;
  std::map<std::pair<int32_t, int32_t>, std::vector<const Location*>> places;
  for (const ScanPrediction& p : run.predictions) {
    bounds[p.truth.building].Add(p.truth);
    if (p.answer.building == p.truth.building) bounds[p.truth.building].Add(p.answer);
    by_floor[{p.truth.building, p.truth.floor}].push_back(&p);
  }
  for (const Location& l : input.known_places) {
    if (!bounds.count(l.building)) continue;
    bounds[l.building].Add(l);
    places[{l.building, l.floor}].push_back(&l);
  }
  std::string legend = "<div class=\"scale\"><span>0 m</span>";
  for (int i = 0; i <= 10; ++i) legend += "<i style=\"background:" + ScaleColour(i / 10.0) + "\"></i>";
  legend += "<span>&ge; " + Num(error_scale, 1) +
            " m (p95)</span> test scan, coloured by its 2D error &nbsp; <span class=\"dot\" style=\"--c:" +
            std::string(kPlaceColour) +
            "\"></span> known place &nbsp; <span class=\"bar\"></span> line to the answer &nbsp; <b style=\"color:" +
            kWrongFloorColour + "\">&times;</b> wrong floor &nbsp; <b style=\"color:" + kWrongBuildingColour +
            "\">&times;</b> wrong building</div>";
  std::string html = legend + "<div class=\"maps\">";
  for (const auto& [key, scans] : by_floor) {
    const auto [building, floor] = key;
    const Bounds& b = bounds[building];
    const double pad = 5.0;
    const double w = std::max(1.0, b.x1 - b.x0) + 2 * pad, h = std::max(1.0, b.y1 - b.y0) + 2 * pad;
    const int width = 560;
    const double plot_w = width - SvgCanvas::kLeft - SvgCanvas::kRight;
    const int height = static_cast<int>(std::clamp(plot_w * h / w, 200.0, 700.0) + SvgCanvas::kTop + SvgCanvas::kBottom);
    // Metres from the building's south-west corner; the plot keeps one scale on both axes.
    const double plot_h = height - SvgCanvas::kTop - SvgCanvas::kBottom;
    const double scale = std::min(plot_w / w, plot_h / h);
    const double span_x = plot_w / scale, span_y = plot_h / scale;
    SvgCanvas svg(width, height, -pad, span_x - pad, -pad, span_y - pad);
    svg.Axes("x (m)", "y (m)");
    for (const Location* l : places[key]) svg.Circle(l->x - b.x0, l->y - b.y0, 1.6, kPlaceColour);
    size_t wrong_floor = 0, wrong_building = 0;
    std::string crosses;
    for (const ScanPrediction* p : scans) {
      if (p->answer.building == building && p->answer.floor == floor) {
        svg.Line(p->truth.x - b.x0, p->truth.y - b.y0, p->answer.x - b.x0, p->answer.y - b.y0, "#d62728", 0.7,
                 "opacity=\"0.55\"");
      } else if (p->answer.building == building) {
        ++wrong_floor;
        crosses += Cross(svg.X(p->truth.x - b.x0), svg.Y(p->truth.y - b.y0), kWrongFloorColour);
      } else {
        ++wrong_building;
        crosses += Cross(svg.X(p->truth.x - b.x0), svg.Y(p->truth.y - b.y0), kWrongBuildingColour);
      }
    }
    for (const ScanPrediction* p : scans) {
      if (p->answer.building != building || p->answer.floor != floor) continue;
      svg.Circle(p->truth.x - b.x0, p->truth.y - b.y0, 2.6, ScaleColour(p->error_m / error_scale));
    }
    svg.Raw(crosses);
    char caption[256];
    std::snprintf(caption, sizeof caption,
                  "building %d, floor %d: %zu test scans, %zu known places; %zu answered on another floor, %zu in "
                  "another building",
                  building, floor, scans.size(), places[key].size(), wrong_floor, wrong_building);
    html += "<figure>" + svg.Finish(caption) + "<figcaption>" + HtmlEscape(caption) +
            ". Axes: metres from (" + Num(b.x0, 1) + ", " + Num(b.y0, 1) + ").</figcaption></figure>";
  }
  return html + "</div>";
}

constexpr const char* kStyle = R"css(
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",sans-serif;margin:0 auto;max-width:1180px;padding:18px 24px;color:#1d2430;background:#fafbfc}
h1{font-size:22px;margin:4px 0}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #dde2e8;padding-bottom:4px}
.sub{color:#5a6472;margin:0 0 10px}code{font:12px ui-monospace,monospace;background:#eef1f4;padding:1px 4px;border-radius:3px}
table{border-collapse:collapse;margin:6px 0;background:#fff}th,td{border:1px solid #dde2e8;padding:3px 9px;text-align:right}
th{background:#f1f4f7}td:first-child,th:first-child{text-align:left}caption{font-weight:600;text-align:left;padding:2px 0}
svg{background:#fff;border:1px solid #dde2e8;border-radius:4px;max-width:100%;height:auto}
svg text{font:11px system-ui,sans-serif;fill:#333}svg text.axis{font-size:12px}svg text.mark{font-size:11px;font-weight:600}
svg text.chosen{fill:#d00}.note{color:#5a6472;font-style:italic}
.legend .key{display:inline-block;margin-right:16px}.legend .key::before{content:"";display:inline-block;width:18px;height:3px;background:var(--c);vertical-align:middle;margin-right:6px}
.scale{margin:6px 0;color:#444}.scale i{display:inline-block;width:14px;height:10px}.scale span{margin:0 6px}
.dot{display:inline-block;width:7px;height:7px;border-radius:50%;background:var(--c)}.bar{display:inline-block;width:16px;height:2px;background:#d62728;vertical-align:middle}
.maps{display:flex;flex-wrap:wrap;gap:14px}figure{margin:0}figcaption{font-size:12px;color:#5a6472;max-width:560px}
.matrices{display:flex;flex-wrap:wrap;gap:22px;align-items:flex-start}
)css";

std::string Page(const EvalReportInput& input) {
  std::string methods;
  for (const MethodRun& run : input.runs) methods += (methods.empty() ? "" : " vs ") + run.method;
  const MethodRun& first = input.runs.front();
  std::string html = "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
                     "<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">"
                     "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'\">"
                     "<title>fabloc eval: " + HtmlEscape(methods) + "</title><style>" + kStyle + "</style></head><body>";
  html += "<h1>fabloc eval: " + HtmlEscape(methods) + "</h1><p class=\"sub\">trained on <code>" +
          HtmlEscape(input.train_path) + "</code>, tested on <code>" + HtmlEscape(input.test_path) + "</code>, " +
          std::to_string(first.predictions.size()) +
          " test scans. Per-scan answers: <code>predictions.csv</code> beside this page.</p>";
  html += "<h2>Summary</h2>" + SummaryTable(input);
  html += "<h2>Error CDF</h2>" + ErrorCdf(input);
  html += "<h2>Calibration of accuracy_m (" + HtmlEscape(first.method) + ")</h2>" + Calibration(input);
  html += "<h2>Tuning surface</h2>" + TuningSurface(input);
  for (const MethodRun& run : input.runs) {
    html += "<h2>Floor confusion per building (" + HtmlEscape(run.method) + ")</h2>" + ConfusionMatrices(run);
  }
  html += "<h2>Assignments per building and floor (" + HtmlEscape(first.method) + ")</h2>" + AssignmentMaps(input);
  return html + "</body></html>\n";
}

std::string PredictionsCsv(const EvalReportInput& input) {
  std::string csv =
      "method,scan,truth_building,truth_floor,truth_x,truth_y,answer_building,answer_floor,answer_x,answer_y,"
      "answered,error_m,confidence,accuracy_m,new_place_probability\n";
  char line[512];
  for (const MethodRun& run : input.runs) {
    csv.reserve(csv.size() + run.predictions.size() * 140);
    for (size_t i = 0; i < run.predictions.size(); ++i) {
      const ScanPrediction& p = run.predictions[i];
      std::snprintf(line, sizeof line, "%s,%zu,%d,%d,%.4f,%.4f,%d,%d,%.4f,%.4f,%d,%.4f,%.6f,%.4f,%.6f\n",
                    run.method.c_str(), i, p.truth.building, p.truth.floor, p.truth.x, p.truth.y, p.answer.building,
                    p.answer.floor, p.answer.x, p.answer.y, p.answered ? 1 : 0, p.error_m, p.confidence,
                    p.accuracy_m, p.new_place_probability);
      csv += line;
    }
  }
  return csv;
}

}  // namespace

ScanPrediction PredictionOf(const Location& truth, const LocalizeResult* answer, const Location& fallback) {
  ScanPrediction p;
  p.truth = truth;
  p.answered = answer != nullptr;
  p.answer = answer != nullptr ? answer->location : fallback;
  p.error_m = std::hypot(truth.x - p.answer.x, truth.y - p.answer.y);
  if (answer != nullptr) {
    p.confidence = answer->confidence;
    p.accuracy_m = answer->accuracy_m;
    p.new_place_probability = answer->new_place_probability;
  }
  return p;
}

Status PrepareReportDir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return Status::InvalidArgument("--report " + dir + ": cannot create the directory: " + ec.message());
  return Status::Ok();
}

Status WriteEvalReport(const std::string& dir, const EvalReportInput& input) {
  if (input.runs.empty()) return Status::InvalidArgument("eval report: no evaluated method to report");
  FABLOC_RETURN_IF_ERROR(PrepareReportDir(dir));
  FABLOC_RETURN_IF_ERROR(WriteFileAtomically(dir + "/predictions.csv", PredictionsCsv(input)));
  return WriteFileAtomically(dir + "/index.html", Page(input));
}

}  // namespace fabloc::cli
