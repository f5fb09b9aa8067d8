// Replaying test scans as tracks; see track_eval.h.
#include "client/track_eval.h"

#include <algorithm>
#include <chrono>
#include <string>

#include "core/answer_quality.h"
#include "core/track_replay.h"
#include "core/track_sequences.h"
#include "core/track_session.h"

namespace fabloc::cli {
namespace {

// Dataset timestamps are seconds from any origin (WiFine's start at 0); the API takes Unix ms, where
// 0 means "no timestamp". Shifting every clock by the same amount keeps the intervals.
constexpr int64_t kClockOrigin = 1'000'000'000'000;

}  // namespace

StatusOr<TrackedEvaluation> EvaluateTracks(const SiteModel& model, const std::vector<LabelledScan>& test,
                                           const LocalizeOptions& options, const Location& fallback,
                                           std::vector<ScanPrediction>* predictions) {
  TrackedEvaluation out;
  if (predictions != nullptr) predictions->assign(test.size(), ScanPrediction());
  MetricsAccumulator tracked, single, replayed;
  AnswerQualityAccumulator quality;
  const std::vector<std::vector<size_t>> tracks = SplitIntoTracks(test);
  out.tracks = tracks.size();
  out.latency_ms.reserve(test.size());
  std::vector<ReplayedScan> replay;
  std::vector<size_t> replay_scans;  // the test scan of each of `replay`
  for (const std::vector<size_t>& track : tracks) {
    std::string token;
    replay.clear();
    replay_scans.clear();
    for (size_t i : track) {
      const LabelledScan& s = test[i];
      StatusOr<LocalizeResult> alone = model.Localize(s.readings, options);
      single.Add(s.location, alone.ok() ? alone->location : fallback);
      TrackScan scan;
      scan.site = "eval";
      scan.model_version = "eval";
      scan.token = token;
      scan.timestamp_ms = kClockOrigin + s.timestamp * 1000;
      scan.now_ms = scan.timestamp_ms;
      const auto start = std::chrono::steady_clock::now();
      StatusOr<TrackStep> step = LocalizeInTrack(model, scan, s.readings, options);
      const std::chrono::duration<double, std::milli> took = std::chrono::steady_clock::now() - start;
      out.latency_ms.push_back(took.count());
      if (predictions != nullptr) {
        (*predictions)[i] = PredictionOf(s.location, step.ok() ? &step->result : nullptr, fallback);
      }
      if (!step.ok()) {
        tracked.Add(s.location, fallback);
        replayed.Add(s.location, fallback);
        token.clear();
        continue;
      }
      tracked.Add(s.location, step->result.location);
      // As LocalizeBatch replays a batch: the answered scans, a segment starting where the track did.
      replay.push_back(ReplayedScan{step->result.location, step->result.accuracy_m, scan.timestamp_ms,
                                    token.empty() || step->reset != TrackResetReason::kNone});
      replay_scans.push_back(i);
      quality.Add(s.location, step->result);
      out.resets += step->reset != TrackResetReason::kNone;
      token = std::move(step->token);
      out.max_token_chars = std::max(out.max_token_chars, token.size());
    }
    ReplayTrack(&replay);
    for (size_t k = 0; k < replay.size(); ++k) replayed.Add(test[replay_scans[k]].location, replay[k].location);
  }
  out.tracked = tracked.Finish();
  out.single = single.Finish();
  out.replayed = replayed.Finish();
  out.accuracy_coverage = quality.accuracy_coverage();
  out.mean_accuracy_m = quality.mean_accuracy_m();
  return out;
}

}  // namespace fabloc::cli
