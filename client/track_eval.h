// `fabloc eval --track`: the test scans replayed as tracks through the token API's code path
// (LocalizeInTrack, track_session.h), scored against the same scans answered alone.
//
// Tracks are the test scans grouped by phone, then user, in time order, cut where more than
// kTrackGapSeconds pass (track_sequences.h). Each track starts with no token; every later scan
// sends the token of the answer before it.
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "client/eval_report.h"
#include "core/evaluation.h"
#include "core/scan.h"
#include "core/site_model.h"
#include "core/status.h"

namespace fabloc::cli {

struct TrackedEvaluation {
  EvalMetrics tracked;
  EvalMetrics single;
  // The tracked answers replayed as a log (track_replay.h: each revised by the scans after it in its
  // track), as LocalizeBatch with `replay` answers them.
  EvalMetrics replayed;
  size_t tracks = 0;
  size_t resets = 0;  // scans a track restarted at (not counting the first of each track)
  size_t max_token_chars = 0;
  // accuracy_m of the tracked answers: the share whose error it covers, and its mean (unset when no
  // tracked answer carried one).
  std::optional<double> accuracy_coverage, mean_accuracy_m;
  // Each tracked call's time (LocalizeInTrack: the token read, the answer, the filter and the new
  // token), in ms, in replay order: what a client of the token API waits for.
  std::vector<double> latency_ms;
};

// Scans the model refuses are scored at `fallback`, alone and tracked alike. With `predictions`,
// the tracked answers too, one per test scan in test-file order (for --report).
StatusOr<TrackedEvaluation> EvaluateTracks(const SiteModel& model, const std::vector<LabelledScan>& test,
                                           const LocalizeOptions& options, const Location& fallback,
                                           std::vector<ScanPrediction>* predictions = nullptr);

}  // namespace fabloc::cli
