// The report of `fabloc eval --report DIR`: DIR/index.html, one self-contained page (inline SVG and
// CSS, no script, no external URL) with the run's summary, error CDF, calibration of accuracy_m,
// tuning surface, floor confusion and assignment maps, and DIR/predictions.csv with every scan.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/scan.h"
#include "core/site_model.h"
#include "core/status.h"

namespace fabloc::cli {

// One test scan's answer by one method.
struct ScanPrediction {
  Location truth;
  Location answer;
  bool answered = true;  // false: the method refused the scan and `answer` is the fallback
  double error_m = 0.0;  // 2D
  double confidence = 0.0;
  double accuracy_m = 0.0;
  double new_place_probability = 0.0;
};

// A test scan's prediction: its truth and `answer`, or, when the method refused the scan (null),
// the `fallback` location it is scored at.
ScanPrediction PredictionOf(const Location& truth, const LocalizeResult* answer, const Location& fallback);

// One method's evaluation: what `--json` prints for it, and its answers in test-file order.
struct MethodRun {
  std::string method;
  nlohmann::json summary;
  std::vector<ScanPrediction> predictions;
};

struct EvalReportInput {
  std::string train_path, test_path;
  // The evaluated method first (with --track, its tracked answers, then its single-scan ones), then
  // the --compare one.
  std::vector<MethodRun> runs;
  std::vector<Location> known_places;
  std::vector<TuningPoint> tuning_surface;  // empty: the detector was given, not tuned
  DetectorParams chosen;                    // the detector the model uses
};

// Creates DIR if needed, so that a bad --report fails before the evaluation runs.
Status PrepareReportDir(const std::string& dir);

// Creates DIR if needed and writes DIR/index.html and DIR/predictions.csv (one row per scan and
// method). Errors name the file that could not be written.
Status WriteEvalReport(const std::string& dir, const EvalReportInput& input);

}  // namespace fabloc::cli
