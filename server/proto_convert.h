// Conversions between the fabloc.v1 messages and the core's types, validating what callers send.
//
// Inbound conversions check every field they copy and name the offending one in the error
// ("scans[12].readings[3].rssi_dbm: NaN is not a valid RSSI"). Outbound ones are plain copies.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/site_model.h"
#include "core/status.h"
#include "core/track_session.h"
#include "fabloc/v1/localizer.pb.h"
#include "server/site_registry.h"

namespace fabloc::server {

inline constexpr int32_t kMaxTopK = 1000;

// The readings of one scan; `path` prefixes field names ("" gives "readings[3]", "scans[5]" gives
// "scans[5].readings[3]"). Rejects a duplicate BSSID naming both readings. An empty scan is
// refused when `allow_empty` is false.
StatusOr<std::vector<Reading>> ReadingsFromProto(
    const google::protobuf::RepeatedPtrField<v1::Reading>& readings, std::string_view path,
    bool allow_empty);

// The first pair of readings (earlier, later) with the same BSSID, if any.
std::optional<std::pair<size_t, size_t>> RepeatedBssid(const std::vector<Reading>& readings);

// Appends `scans` to `out`; field names count from `first_index` (the scans of earlier batches).
Status AppendScansFromProto(const google::protobuf::RepeatedPtrField<v1::LabelledScan>& scans,
                            size_t first_index, std::vector<LabelledScan>* out);

// TrainOptions as the API documents them: zero fields take the defaults; pzge and pzgne both set
// fix the detector (unless `tune`), neither set tunes, one alone is an error.
StatusOr<TrainOptions> TrainOptionsFromProto(const v1::TrainOptions& options);

// The answer mode and top_k of a LocalizeRequest.
StatusOr<LocalizeOptions> LocalizeOptionsFromProto(const v1::LocalizeRequest& request);
// The same from its two fields (`answer` a v1::AnswerMode number, maybe not one of its values).
StatusOr<LocalizeOptions> LocalizeOptionsOf(int answer, int32_t top_k);

void LocationToProto(const Location& location, v1::Location* out);

void LocalizeResultToProto(const LocalizeResult& result, v1::LocalizeResponse* out);

// A tracked answer: the result, the next track_token and, when the track restarted, track_reset.
void TrackStepToProto(const TrackStep& step, v1::LocalizeResponse* out);

// A site's entry as the API shows it (model facts filled in when a model serves).
void SiteToProto(const SiteSnapshot& site, v1::Site* out);

// "2024-05-01T12:34:56.789Z".
std::string FormatRfc3339(int64_t unix_ms);

}  // namespace fabloc::server
