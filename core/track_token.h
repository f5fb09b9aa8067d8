// Track tokens: the whole state of a track, handed to the client with each answer and sent back
// with its next scan, so the server keeps no per-device memory and any replica can answer any
// scan of a track.
//
// A token is opaque text (base64url, at most kMaxTrackTokenChars, typically ~150): a format
// version, the site and model version it belongs to, when it was issued (server clock) and when its
// last scan was taken (phone clock), the track's heaviest places with weights quantised to 1/16
// nat, the smoother's state and the track's anchor (millimetres), and an HMAC-SHA256 (truncated to 128 bits) over all of that. The MAC key is a digest of the
// model file's bytes (TrackKeyOf): replicas serving the same stored model agree on it without any
// configuration, and a client that has not got the model file cannot forge a token.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/status.h"
#include "core/track_filter.h"

namespace fabloc {

inline constexpr size_t kMaxTrackTokenChars = 1024;
// Format 2 added the track's anchor (TrackState::anchor); tokens of format 1, issued before it,
// still read (without an anchor), so a track survives the servers' upgrade.
inline constexpr uint8_t kTrackTokenFormat = 2;

struct TrackToken {
  std::string site;
  std::string model_version;
  int64_t issued_at_ms = 0;  // the issuing server's clock (Unix ms)
  TrackState state;          // state.timestamp_ms: the phone's clock at the last scan (0: unknown)
};

// The MAC key of a model's track tokens: SHA-256 of its serialized bytes (32 bytes).
std::string TrackKeyOf(std::string_view model_bytes);

// The token text of `token` under `key`. Weights are quantised as ParseTrackToken reads them back.
std::string EncodeTrackToken(const TrackToken& token, std::string_view key);

// Reads a token's fields without checking its MAC (the key depends on the model version it names).
// INVALID_ARGUMENT naming `track_token` for text that is not a well-formed token of this format.
StatusOr<TrackToken> ParseTrackToken(std::string_view text);

// True when `text` carries a valid MAC under `key`.
bool TrackTokenAuthentic(std::string_view text, std::string_view key);

}  // namespace fabloc
