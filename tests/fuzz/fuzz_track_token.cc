// libFuzzer target: the track token reader (ParseTrackToken, TrackTokenAuthentic), which reads
// text every client sends back with its next scan.
//
// Besides "no crash, no sanitizer report", it checks the reader's contract: a refusal names
// track_token; an accepted token stays within its documented bounds, and writing it back (under
// any key) gives a token that reads back to the same fields and that the same key authenticates.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "core/track_token.h"

namespace {

void Check(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "contract violated: %s\n", what);
    std::abort();
  }
}

bool SameFields(const fabloc::TrackToken& a, const fabloc::TrackToken& b) {
  if (a.site != b.site || a.model_version != b.model_version || a.issued_at_ms != b.issued_at_ms ||
      a.state.timestamp_ms != b.state.timestamp_ms || a.state.has_motion != b.state.has_motion ||
      a.state.places.size() != b.state.places.size() || a.state.has_anchor != b.state.has_anchor) {
    return false;
  }
  if (a.state.has_anchor) {
    const fabloc::Location& p = a.state.anchor;
    const fabloc::Location& q = b.state.anchor;
    if (p.building != q.building || p.floor != q.floor || p.x != q.x || p.y != q.y) return false;
  }
  for (size_t i = 0; i < a.state.places.size(); ++i) {
    if (a.state.places[i].place != b.state.places[i].place) return false;
    if (std::abs(a.state.places[i].weight - b.state.places[i].weight) > 1e-9) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::string key = fabloc::TrackKeyOf("fuzz model bytes");
  (void)fabloc::TrackTokenAuthentic(text, key);
  fabloc::StatusOr<fabloc::TrackToken> parsed = fabloc::ParseTrackToken(text);
  if (!parsed.ok()) {
    Check(parsed.status().code() == fabloc::StatusCode::kInvalidArgument, "a refusal is INVALID_ARGUMENT");
    Check(parsed.status().message().find("track_token") != std::string::npos, "a refusal names track_token");
    return 0;
  }
  Check(text.size() <= fabloc::kMaxTrackTokenChars, "an accepted token is within the size bound");
  double total = 0.0;
  for (const fabloc::TrackPlace& p : parsed->state.places) {
    Check(std::isfinite(p.weight) && p.weight >= 0.0, "finite, non-negative weights");
    total += p.weight;
  }
  Check(parsed->state.places.empty() || std::abs(total - 1.0) < 1e-6, "weights sum to 1");
  const std::string written = fabloc::EncodeTrackToken(*parsed, key);
  Check(fabloc::TrackTokenAuthentic(written, key), "a written token is authentic under its key");
  fabloc::StatusOr<fabloc::TrackToken> again = fabloc::ParseTrackToken(written);
  Check(again.ok(), "a written token reads back");
  Check(SameFields(*parsed, *again), "a written token reads back to the same fields");
  return 0;
}
