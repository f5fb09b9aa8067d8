// One scan of a track, token in and token out: the code path the server's Localize and
// LocalizeBatch run and `fabloc eval --track` replays.
//
// With no token the scan starts a track. A token is refused (INVALID_ARGUMENT naming track_token)
// when it is malformed, belongs to another site, or fails its MAC under the serving model's key.
// It starts a fresh track, and says why, when it names another model version of this site (the
// site was retrained: the places it names mean nothing now), when it was issued more than
// kTrackTokenLifetimeMs ago, when the scan's timestamp goes backwards, when more than
// kTrackGapSeconds passed since its last scan, or when the filter finds the scan beyond what the
// track can explain.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/site_model.h"
#include "core/status.h"
#include "core/track_filter.h"
#include "core/track_token.h"

namespace fabloc {

inline constexpr int64_t kTrackTokenLifetimeMs = 10 * 60 * 1000;

enum class TrackResetReason {
  kNone,
  kModelChanged,       // the token names another model version of the site
  kExpired,            // issued more than kTrackTokenLifetimeMs ago
  kTimeWentBackwards,  // timestamp_ms earlier than the token's last scan
  kGap,                // more than kTrackGapSeconds since the token's last scan
  kUnexplainedMotion,  // the scan is beyond where the track could have walked
};

struct TrackScan {
  std::string_view site;
  std::string_view model_version;  // of `model`
  std::string_view token;          // empty: start a track
  int64_t timestamp_ms = 0;        // the phone's clock when the scan was taken (0: unknown)
  int64_t now_ms = 0;              // the server's clock (Unix ms)
};

struct TrackStep {
  LocalizeResult result;
  std::string token;
  TrackResetReason reset = TrackResetReason::kNone;
  std::string reset_message;
};

// The token `text` read for a scan of `site` on `model` (its `model_version`), refused as
// LocalizeInTrack refuses it (INVALID_ARGUMENT naming track_token). A token of another model
// version of the site passes: it resets its track rather than being refused.
StatusOr<TrackToken> ReadTrackToken(const SiteModel& model, std::string_view site,
                                    std::string_view model_version, std::string_view text);

StatusOr<TrackStep> LocalizeInTrack(const SiteModel& model, const TrackScan& scan,
                                    const std::vector<Reading>& readings, const LocalizeOptions& options);

}  // namespace fabloc
