// `fabloc eval --report DIR` as a user runs it: the real CLI on slices of the bundled UJIIndoorLoc
// data. The page must be self-contained (no script, no URL to anywhere), carry every --json key and
// each section, and predictions.csv must hold one row per test scan and method with the answer
// the metrics were computed from.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/testing/file_contents.h"
#include "tests/testing/run_command.h"
#include "tests/testing/server_process.h"
#include "tests/testing/uji_subset.h"

namespace fabloc {
namespace {

// Every reference the HTML makes to something outside itself (an empty list when self-contained).
std::vector<std::string> ExternalReferences(const std::string& html) {
  std::vector<std::string> found;
  const std::regex attribute(R"re(\b(src|href|xlink:href|action|srcset|poster)\s*=\s*["']?([^"'\s>]*))re",
                             std::regex::icase);
  for (auto it = std::sregex_iterator(html.begin(), html.end(), attribute); it != std::sregex_iterator(); ++it) {
    if ((*it)[2].str().rfind('#', 0) != 0) found.push_back(it->str());
  }
  const std::regex outside(R"re(url\(|@import|<script|<iframe|<link|<img|[a-z][a-z0-9+.-]*://)re", std::regex::icase);
  for (auto it = std::sregex_iterator(html.begin(), html.end(), outside); it != std::sregex_iterator(); ++it) {
    found.push_back(it->str());
  }
  return found;
}

class EvalReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    train_ = work_.path() + "/train.csv";
    test_ = work_.path() + "/test.csv";
    ASSERT_TRUE(testing::WriteUjiSubset(train_, 1500));
    ASSERT_TRUE(testing::WriteUjiSubset(test_, 200, 1500));
  }

  testing::CommandResult Eval(std::vector<std::string> extra) {
    std::vector<std::string> argv = {FABLOC_CLI_BIN, "eval", "--train", train_, "--test", test_};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return testing::RunCommand(argv);
  }

  testing::ScopedTempDir work_{"fabloc-eval-report"};
  std::string train_, test_;
};

TEST_F(EvalReportTest, TunedRunWritesASelfContainedPageWithEverySection) {
  const std::string dir = work_.path() + "/report";
  const testing::CommandResult run = Eval({"--report", dir, "--compare", "knn", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run;
  const nlohmann::json summary = nlohmann::json::parse(run.out);
  ASSERT_TRUE(summary.contains("compare") && summary["compare"].contains("knn")) << summary.dump();

  const std::string html = testing::FileContents(dir + "/index.html");
  ASSERT_FALSE(html.empty());
  const std::vector<std::string> external = ExternalReferences(html);
  EXPECT_TRUE(external.empty()) << "first external reference: " << external.front();
  for (const char* section : {"<h2>Summary", "<h2>Error CDF", "<h2>Calibration", "<h2>Tuning surface",
                              "<h2>Floor confusion", "<h2>Assignments"}) {
    EXPECT_NE(html.find(section), std::string::npos) << section;
  }
  for (const auto& [key, value] : summary.items()) {
    if (key == "compare") continue;
    EXPECT_NE(html.find("<code>" + key + "</code>"), std::string::npos) << key << " missing from the summary";
  }
  EXPECT_NE(html.find("<th>knn</th>"), std::string::npos);
  // Tuning scored its grid: the surface has a cell per point and marks the chosen one.
  EXPECT_NE(html.find("aria-label=\"tuning surface\""), std::string::npos);
  EXPECT_NE(html.find(">chosen<"), std::string::npos);
  const std::regex cell("<title>ln PzGe ");
  const auto cells = std::distance(std::sregex_iterator(html.begin(), html.end(), cell), std::sregex_iterator());
  EXPECT_GE(cells, 50);

  // predictions.csv: a row per scan and method; its errors give the summary's mean error.
  std::ifstream csv(dir + "/predictions.csv");
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  EXPECT_EQ(line,
            "method,scan,truth_building,truth_floor,truth_x,truth_y,answer_building,answer_floor,answer_x,answer_y,"
            "answered,error_m,confidence,accuracy_m,new_place_probability");
  size_t rows = 0, fabmap_rows = 0;
  double fabmap_error_sum = 0.0;
  while (std::getline(csv, line)) {
    ++rows;
    std::vector<std::string> cols;
    std::stringstream fields(line);
    for (std::string f; std::getline(fields, f, ',');) cols.push_back(f);
    ASSERT_EQ(cols.size(), 15u) << line;
    if (cols[0] == "fabmap") {
      ++fabmap_rows;
      const double error = std::stod(cols[11]);
      EXPECT_NEAR(error, std::hypot(std::stod(cols[4]) - std::stod(cols[8]), std::stod(cols[5]) - std::stod(cols[9])),
                  1e-3);
      fabmap_error_sum += error;
      const double confidence = std::stod(cols[12]);
      EXPECT_GE(confidence, 0.0);
      EXPECT_LE(confidence, 1.0);
    }
  }
  const size_t scans = summary["test_scans"].get<size_t>();
  EXPECT_EQ(fabmap_rows, scans);
  EXPECT_EQ(rows, 2 * scans);
  EXPECT_NEAR(fabmap_error_sum / scans, summary["mean_error_m"].get<double>(), 1e-2);
}

// The mean error of each method's rows of DIR/predictions.csv, by method.
std::map<std::string, std::pair<size_t, double>> MeanErrorByMethod(const std::string& dir) {
  std::map<std::string, std::pair<size_t, double>> out;
  std::ifstream csv(dir + "/predictions.csv");
  std::string line;
  std::getline(csv, line);
  while (std::getline(csv, line)) {
    std::vector<std::string> cols;
    std::stringstream fields(line);
    for (std::string f; std::getline(fields, f, ',');) cols.push_back(f);
    if (cols.size() != 15u) {
      ADD_FAILURE() << line;
      continue;
    }
    auto& [rows, sum] = out[cols[0]];
    ++rows;
    sum += std::stod(cols[11]);
  }
  for (auto& [method, entry] : out) entry.second /= static_cast<double>(entry.first);
  return out;
}

// The cells after the key in the report's summary table row for `key`, one per run.
std::vector<std::string> SummaryRow(const std::string& html, const std::string& key) {
  const std::string start = "<tr><td><code>" + key + "</code></td>";
  const size_t at = html.find(start);
  if (at == std::string::npos) return {};
  const size_t end = html.find("</tr>", at);
  std::vector<std::string> cells;
  for (size_t cell = html.find("<td>", at + start.size()); cell < end; cell = html.find("<td>", cell + 1)) {
    const size_t close = html.find("</td>", cell);
    cells.push_back(html.substr(cell + 4, close - cell - 4));
  }
  return cells;
}

// With --track the report shows what --json scores: the tracked answers as the method's, and the
// same scans answered alone beside them. Trained on walks enough that the fit keeps a filter.
TEST_F(EvalReportTest, TrackedRunReportsTheTrackedAnswersBesideTheSingleScanOnes) {
  train_ = work_.path() + "/tracking_train.csv";
  ASSERT_TRUE(testing::WriteUjiTrackingTrainingSet(train_));
  const std::string dir = work_.path() + "/tracked";
  const testing::CommandResult run = Eval({"--report", dir, "--track", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run;
  const nlohmann::json summary = nlohmann::json::parse(run.out);
  const double tracked = summary["mean_error_m"].get<double>();
  const double single = summary["single_scan_mean_error_m"].get<double>();
  ASSERT_GT(std::abs(tracked - single), 0.05) << "tracking changed nothing here: the test could not tell the two apart";
  // Latencies too: query_ms_* are the tracked calls', the single-scan calls' beside them.
  for (const char* key : {"query_ms_p50", "query_ms_p99", "single_scan_query_ms_p50", "single_scan_query_ms_p99"}) {
    ASSERT_TRUE(summary.contains(key)) << key;
    EXPECT_GT(summary[key].get<double>(), 0.0) << key;
  }
  EXPECT_LE(summary["query_ms_p50"].get<double>(), summary["query_ms_p99"].get<double>());
  // The same tracks replayed as logs (track_replay.h), scored beside them.
  ASSERT_TRUE(summary.contains("replayed_mean_error_m"));
  EXPECT_GT(summary["replayed_mean_error_m"].get<double>(), 0.0);
  EXPECT_NE(summary["replayed_mean_error_m"].get<double>(), tracked) << "the replay moved no answer";

  const auto by_method = MeanErrorByMethod(dir);
  ASSERT_EQ(by_method.size(), 2u);
  ASSERT_TRUE(by_method.count("fabmap") && by_method.count("fabmap-single-scan"));
  const size_t scans = summary["test_scans"].get<size_t>();
  EXPECT_EQ(by_method.at("fabmap").first, scans);
  EXPECT_EQ(by_method.at("fabmap-single-scan").first, scans);
  EXPECT_NEAR(by_method.at("fabmap").second, tracked, 1e-3);
  EXPECT_NEAR(by_method.at("fabmap-single-scan").second, single, 1e-3);

  const std::string html = testing::FileContents(dir + "/index.html");
  EXPECT_NE(html.find("<th>fabmap-single-scan</th>"), std::string::npos);
  // The summary table's latency rows carry both runs' own figures, the tracked calls' first.
  for (const char* key : {"query_ms_p50", "query_ms_p99"}) {
    const std::vector<std::string> cells = SummaryRow(html, key);
    ASSERT_EQ(cells.size(), 2u) << key;
    EXPECT_NE(cells[0], "&ndash;") << key;
    EXPECT_NE(cells[1], "&ndash;") << key << ": the single-scan run has no latency";
  }
  EXPECT_TRUE(ExternalReferences(html).empty());
}

TEST_F(EvalReportTest, FixedDetectorRunSaysThereIsNoSurface) {
  const std::string dir = work_.path() + "/fixed";
  const testing::CommandResult run =
      Eval({"--report", dir, "--pzge", std::to_string(testing::kTestPzge), "--pzgne", std::to_string(testing::kTestPzgne)});
  ASSERT_EQ(run.exit_code, 0) << run;
  EXPECT_NE(run.out.find("score"), std::string::npos) << "the text summary still prints";
  const std::string html = testing::FileContents(dir + "/index.html");
  EXPECT_NE(html.find("not tuned: there is no surface"), std::string::npos);
  EXPECT_TRUE(ExternalReferences(html).empty());
}

TEST_F(EvalReportTest, UnwritableDirectoryIsAClearError) {
  const std::string blocker = work_.path() + "/file";
  std::ofstream(blocker) << "x";
  const testing::CommandResult run = Eval({"--report", blocker + "/sub", "--pzge", "0.3", "--pzgne", "0.01"});
  EXPECT_EQ(run.exit_code, 1) << run;
  EXPECT_NE(run.err.find(blocker), std::string::npos) << run;
}

}  // namespace
}  // namespace fabloc
