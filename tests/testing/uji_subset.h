// A small slice of the bundled UJIIndoorLoc training set, written as a CSV file, for integration
// tests that train a real site through the real client (`fabloc train`, HTTP text/csv, gRPC) and
// must stay fast: a few hundred rows train in well under a second with fixed detector parameters.
#pragma once

#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "core/csv_dataset.h"
#include "core/scan.h"

namespace fabloc::testing {

// Detector parameters that skip tuning (tuning dominates training time).
inline constexpr double kTestPzge = 0.3;
inline constexpr double kTestPzgne = 0.01;

// One run of data rows: `rows` of them after skipping `skip`.
struct UjiRows {
  size_t rows = 0;
  size_t skip = 0;
};

// The header and the data rows of each of `runs` (in file order, runs in the order given) of
// FABLOC_SOURCE_DIR/data/ujiindoorloc-training.csv.gz, written to `path` as plain CSV. Returns
// false (after ADD_FAILURE) if the data cannot be read or written.
inline bool WriteUjiRows(const std::string& path, const std::vector<UjiRows>& runs) {
  const std::string source = std::string(FABLOC_SOURCE_DIR) + "/data/ujiindoorloc-training.csv.gz";
  StatusOr<std::string> text = ReadMaybeGzipFile(source);
  if (!text.ok()) {
    ADD_FAILURE() << text.status().ToString();
    return false;
  }
  std::vector<std::string_view> lines;
  for (size_t begin = 0; begin < text->size();) {
    size_t end = text->find('\n', begin);
    if (end == std::string::npos) end = text->size();
    lines.push_back(std::string_view(*text).substr(begin, end - begin));
    begin = end + 1;
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!lines.empty()) out << lines[0] << '\n';
  for (const UjiRows& run : runs) {
    for (size_t i = 1 + run.skip; i < lines.size() && i <= run.skip + run.rows; ++i) out << lines[i] << '\n';
  }
  out.close();
  if (!out) {
    ADD_FAILURE() << "cannot write " << path;
    return false;
  }
  return true;
}

// The header and the first `rows` data rows after `skip` (so that two calls can give two different
// training sets).
inline bool WriteUjiSubset(const std::string& path, size_t rows, size_t skip = 0) {
  return WriteUjiRows(path, {UjiRows{rows, skip}});
}

// A training file for tests of tracking: 3,000 rows around the test rows 1,500-1,700 (those left
// out), walks enough that the tracking fit keeps a filter even where it must not lose when the
// held-out walkers take turns (track_fitting.h); the first 1,500 rows alone leave it off.
inline bool WriteUjiTrackingTrainingSet(const std::string& path) {
  return WriteUjiRows(path, {UjiRows{1500, 0}, UjiRows{1500, 1700}});
}

// The scans of a CSV written by WriteUjiSubset (for requests whose answers tests can predict).
inline std::vector<LabelledScan> ReadScans(const std::string& path) {
  StatusOr<std::vector<LabelledScan>> scans = LoadUjiCsvFile(path);
  if (!scans.ok()) {
    ADD_FAILURE() << scans.status().ToString();
    return {};
  }
  return std::move(scans).value();
}

// Scans of building 0 of the bundled training set (loaded once), the training set of the
// integration tests' sites.
inline const std::vector<LabelledScan>& Building0() {
  static const std::vector<LabelledScan>* scans = [] {
    auto all = LoadUjiCsvFile(FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz");
    EXPECT_TRUE(all.ok()) << all.status().ToString();
    auto* out = new std::vector<LabelledScan>;
    if (all.ok()) {
      for (LabelledScan& s : *all) {
        if (s.location.building == 0) out->push_back(std::move(s));
      }
    }
    return out;
  }();
  return *scans;
}

// Every `step`-th scan of `scans` from `offset`.
inline std::vector<LabelledScan> EveryNth(const std::vector<LabelledScan>& scans, size_t step, size_t offset) {
  std::vector<LabelledScan> out;
  for (size_t i = offset; i < scans.size(); i += step) out.push_back(scans[i]);
  return out;
}

}  // namespace fabloc::testing
