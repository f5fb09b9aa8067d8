// One scan of a track through its token; see track_session.h.
#include "core/track_session.h"

#include <algorithm>

#include "core/site_model_impl.h"
#include "core/track_sequences.h"
#include "core/track_token.h"

namespace fabloc {

StatusOr<TrackToken> ReadTrackToken(const SiteModel& model, std::string_view site,
                                    std::string_view model_version, std::string_view text) {
  StatusOr<TrackToken> token = ParseTrackToken(text);
  if (!token.ok()) return token.status();
  if (token->site != site) {
    return Status::InvalidArgument("track_token: belongs to site '" + token->site.substr(0, 63) +
                                   "', not '" + std::string(site) + "'; start a new track with no token");
  }
  // Another version's key is not at hand; such a token only resets its track.
  if (token->model_version == model_version && !TrackTokenAuthentic(text, model.impl().track_key)) {
    return Status::InvalidArgument("track_token: fails its integrity check (altered, or not issued by this "
                                   "site's model); start a new track with no token");
  }
  return token;
}

StatusOr<TrackStep> LocalizeInTrack(const SiteModel& model, const TrackScan& scan,
                                    const std::vector<Reading>& readings, const LocalizeOptions& options) {
  if (scan.timestamp_ms < 0) {
    return Status::InvalidArgument("timestamp_ms: " + std::to_string(scan.timestamp_ms) +
                                   " is negative; give the scan's time in Unix milliseconds");
  }
  TrackStep step;
  TrackState previous;
  double elapsed_s = 0.0;
  const std::string& key = model.impl().track_key;
  if (!scan.token.empty()) {
    StatusOr<TrackToken> token = ReadTrackToken(model, scan.site, scan.model_version, scan.token);
    if (!token.ok()) return token.status();
    auto reset = [&](TrackResetReason reason, std::string message) {
      step.reset = reason;
      step.reset_message = std::move(message);
    };
    if (token->model_version != scan.model_version) {
      reset(TrackResetReason::kModelChanged, "the track was started on model version " +
                                                 token->model_version.substr(0, 32) + "; version " +
                                                 std::string(scan.model_version) + " serves now");
    } else if (scan.now_ms - token->issued_at_ms > kTrackTokenLifetimeMs) {
      reset(TrackResetReason::kExpired, "the token was issued " +
                                            std::to_string((scan.now_ms - token->issued_at_ms) / 1000) +
                                            " s ago; tokens live " +
                                            std::to_string(kTrackTokenLifetimeMs / 1000) + " s");
    } else if (scan.timestamp_ms > 0 && token->state.timestamp_ms > 0 &&
               scan.timestamp_ms < token->state.timestamp_ms) {
      reset(TrackResetReason::kTimeWentBackwards, "timestamp_ms " + std::to_string(scan.timestamp_ms) +
                                                      " is before the track's last scan at " +
                                                      std::to_string(token->state.timestamp_ms));
    } else {
      // The phone's clock when both scans carry it, else the server's.
      const int64_t elapsed_ms = scan.timestamp_ms > 0 && token->state.timestamp_ms > 0
                                     ? scan.timestamp_ms - token->state.timestamp_ms
                                     : std::max<int64_t>(0, scan.now_ms - token->issued_at_ms);
      elapsed_s = static_cast<double>(elapsed_ms) / 1000.0;
      const uint32_t places = model.info().places;
      const bool in_range = std::all_of(token->state.places.begin(), token->state.places.end(),
                                        [&](const TrackPlace& p) { return p.place < places; });
      if (!in_range) return Status::InvalidArgument("track_token: names a place this model does not have");
      if (elapsed_s > static_cast<double>(kTrackGapSeconds)) {
        reset(TrackResetReason::kGap, std::to_string(elapsed_ms / 1000) + " s since the track's last scan (more than " +
                                          std::to_string(kTrackGapSeconds) + " s)");
      } else {
        previous = std::move(token->state);
      }
    }
  }
  StatusOr<TrackedAnswer> answer = LocalizeTracked(model, readings, options, previous, elapsed_s, scan.timestamp_ms);
  if (!answer.ok()) return answer.status();
  if (answer->motion_reset) {
    step.reset = TrackResetReason::kUnexplainedMotion;
    step.reset_message = "the scan is beyond where the track could have walked in " +
                         std::to_string(static_cast<int64_t>(elapsed_s)) + " s; the track restarts here";
  }
  step.result = std::move(answer->result);
  TrackToken next;
  next.site = std::string(scan.site);
  next.model_version = std::string(scan.model_version);
  next.issued_at_ms = scan.now_ms;
  next.state = std::move(answer->state);
  if (next.state.timestamp_ms == 0 && previous.timestamp_ms > 0) next.state.timestamp_ms = previous.timestamp_ms;
  step.token = EncodeTrackToken(next, key);
  return step;
}

}  // namespace fabloc
