// Encoding, parsing and authenticating track tokens; see track_token.h.
#include "core/track_token.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/base64url.h"

namespace fabloc {
namespace {

constexpr size_t kMacBytes = 16;
constexpr double kStepsPerNat = 16.0;  // weight quantisation: log-weight below the heaviest, in 1/16 nat
constexpr double kMotionUnitsPerMetre = 1000.0;  // the smoother's state and the anchor, in millimetres (and mm^2)
constexpr uint8_t kFirstTrackTokenFormat = 1;
constexpr uint8_t kAnchorFormat = 2;  // the first format with the anchor
constexpr double kMaxAnchorUnits = 1e15;  // an anchor's coordinates within a million km: any site's

std::string Mac(std::string_view key, std::string_view data) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()), reinterpret_cast<const unsigned char*>(data.data()),
       data.size(), digest, &length);
  return std::string(reinterpret_cast<const char*>(digest), std::min<size_t>(length, kMacBytes));
}

void PutVarint(uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

void PutZigzag(int64_t v, std::string* out) {
  PutVarint((static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63), out);
}

void PutString(std::string_view s, std::string* out) {
  out->push_back(static_cast<char>(std::min<size_t>(s.size(), 255)));
  out->append(s.substr(0, 255));
}

class Cursor {
 public:
  explicit Cursor(std::string_view bytes) : bytes_(bytes) {}
  bool Byte(uint8_t* v) {
    if (at_ >= bytes_.size()) return false;
    *v = static_cast<uint8_t>(bytes_[at_++]);
    return true;
  }
  bool Varint(uint64_t* v) {
    *v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      uint8_t b = 0;
      if (!Byte(&b)) return false;
      *v |= static_cast<uint64_t>(b & 0x7f) << shift;
      if ((b & 0x80) == 0) return true;
    }
    return false;
  }
  bool Zigzag(int64_t* v) {
    uint64_t u = 0;
    if (!Varint(&u)) return false;
    *v = static_cast<int64_t>(u >> 1) ^ -static_cast<int64_t>(u & 1);
    return true;
  }
  bool String(std::string* s) {
    uint8_t n = 0;
    if (!Byte(&n) || bytes_.size() - at_ < n) return false;
    s->assign(bytes_.substr(at_, n));
    at_ += n;
    return true;
  }
  bool done() const { return at_ == bytes_.size(); }

 private:
  std::string_view bytes_;
  size_t at_ = 0;
};

Status Malformed(const std::string& why) {
  return Status::InvalidArgument("track_token: " + why + "; send the track_token of the previous answer unchanged, "
                                 "or none to start a new track");
}

}  // namespace

std::string TrackKeyOf(std::string_view model_bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  EVP_Digest(model_bytes.data(), model_bytes.size(), digest, &length, EVP_sha256(), nullptr);
  return std::string(reinterpret_cast<const char*>(digest), length);
}

std::string EncodeTrackToken(const TrackToken& token, std::string_view key) {
  std::string body;
  body.push_back(static_cast<char>(kTrackTokenFormat));
  PutString(token.site, &body);
  PutString(token.model_version, &body);
  PutZigzag(token.issued_at_ms, &body);
  PutZigzag(token.state.timestamp_ms, &body);
  double heaviest = 0.0;
  for (const TrackPlace& p : token.state.places) heaviest = std::max(heaviest, p.weight);
  std::vector<std::pair<uint32_t, uint8_t>> kept;
  for (const TrackPlace& p : token.state.places) {
    if (!(p.weight > 0.0) || kept.size() == kMaxTrackPlaces) continue;
    const double steps = std::round(-kStepsPerNat * std::log(p.weight / heaviest));
    if (steps <= 255.0) kept.push_back({p.place, static_cast<uint8_t>(steps)});
  }
  body.push_back(static_cast<char>(kept.size()));
  for (const auto& [place, steps] : kept) {
    PutVarint(place, &body);
    body.push_back(static_cast<char>(steps));
  }
  body.push_back(token.state.has_motion ? 1 : 0);
  if (token.state.has_motion) {
    const TrackMotion& m = token.state.motion;
    for (double v : {m.x, m.y, m.vx, m.vy}) PutZigzag(std::llround(v * kMotionUnitsPerMetre), &body);
    for (double v : {m.var_position, m.cov_position_velocity, m.var_velocity}) {
      PutZigzag(std::llround(v * kMotionUnitsPerMetre * kMotionUnitsPerMetre), &body);
    }
  }
  body.push_back(token.state.has_anchor ? 1 : 0);
  if (token.state.has_anchor) {
    const Location& a = token.state.anchor;
    PutZigzag(a.building, &body);
    PutZigzag(a.floor, &body);
    for (double v : {a.x, a.y}) PutZigzag(std::llround(v * kMotionUnitsPerMetre), &body);
  }
  body += Mac(key, body);
  return Base64UrlEncode(body);
}

StatusOr<TrackToken> ParseTrackToken(std::string_view text) {
  if (text.size() > kMaxTrackTokenChars) {
    return Malformed(std::to_string(text.size()) + " characters, more than any token has (" +
                     std::to_string(kMaxTrackTokenChars) + ")");
  }
  std::string bytes;
  if (!Base64UrlDecode(text, &bytes)) return Malformed("not a token (bad characters or length)");
  if (bytes.size() < 1 + kMacBytes) return Malformed("truncated");
  const uint8_t format = static_cast<uint8_t>(bytes[0]);
  if (format != kTrackTokenFormat && format != kFirstTrackTokenFormat) {
    return Malformed("token format " + std::to_string(format) + " is not " + std::to_string(kFirstTrackTokenFormat) +
                     " to " + std::to_string(kTrackTokenFormat));
  }
  Cursor in(std::string_view(bytes).substr(1, bytes.size() - 1 - kMacBytes));
  TrackToken token;
  uint8_t count = 0;
  bool ok = in.String(&token.site) && in.String(&token.model_version) && in.Zigzag(&token.issued_at_ms) &&
            in.Zigzag(&token.state.timestamp_ms) && in.Byte(&count) && count <= kMaxTrackPlaces;
  double total = 0.0;
  for (uint8_t k = 0; ok && k < count; ++k) {
    uint64_t place = 0;
    uint8_t steps = 0;
    ok = in.Varint(&place) && place <= UINT32_MAX && in.Byte(&steps);
    if (ok) {
      const double w = std::exp(-static_cast<double>(steps) / kStepsPerNat);
      token.state.places.push_back(TrackPlace{static_cast<uint32_t>(place), w});
      total += w;
    }
  }
  uint8_t has_motion = 0;
  ok = ok && in.Byte(&has_motion) && has_motion <= 1;
  if (ok && has_motion == 1) {
    TrackMotion& m = token.state.motion;
    int64_t v[7];
    for (int k = 0; ok && k < 7; ++k) ok = in.Zigzag(&v[k]);
    const double unit = kMotionUnitsPerMetre, area = kMotionUnitsPerMetre * kMotionUnitsPerMetre;
    m = TrackMotion{v[0] / unit, v[1] / unit, v[2] / unit, v[3] / unit, v[4] / area, v[5] / area, v[6] / area};
    token.state.has_motion = true;
  }
  uint8_t has_anchor = 0;
  if (ok && format >= kAnchorFormat) ok = in.Byte(&has_anchor) && has_anchor <= 1;
  if (ok && has_anchor == 1) {
    int64_t v[4];
    for (int k = 0; ok && k < 4; ++k) ok = in.Zigzag(&v[k]);
    ok = ok && v[0] >= INT32_MIN && v[0] <= INT32_MAX && v[1] >= INT32_MIN && v[1] <= INT32_MAX &&
         std::abs(static_cast<double>(v[2])) <= kMaxAnchorUnits && std::abs(static_cast<double>(v[3])) <= kMaxAnchorUnits;
    if (ok) {
      token.state.anchor = Location{static_cast<int32_t>(v[0]), static_cast<int32_t>(v[1]),
                                    v[2] / kMotionUnitsPerMetre, v[3] / kMotionUnitsPerMetre};
      token.state.has_anchor = true;
    }
  }
  if (!ok || !in.done()) return Malformed("truncated or corrupted");
  for (TrackPlace& p : token.state.places) p.weight /= total;
  return token;
}

bool TrackTokenAuthentic(std::string_view text, std::string_view key) {
  std::string bytes;
  if (!Base64UrlDecode(text, &bytes) || bytes.size() < 1 + kMacBytes) return false;
  const std::string_view body = std::string_view(bytes).substr(0, bytes.size() - kMacBytes);
  const std::string expected = Mac(key, body);
  return CRYPTO_memcmp(expected.data(), bytes.data() + body.size(), kMacBytes) == 0;
}

}  // namespace fabloc
