// Track tokens: round trips, size bound, and refusal of altered, truncated or foreign tokens.
#include "core/track_token.h"

#include <gtest/gtest.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <string>

#include "core/base64url.h"

namespace fabloc {
namespace {

TrackToken FullToken() {
  TrackToken t;
  t.site = std::string(63, 's');  // the longest site name the API allows
  t.model_version = "0000000042";
  t.issued_at_ms = 1'765'000'000'123;
  t.state.timestamp_ms = 1'765'000'000'000;
  double w = 0.3;
  for (uint32_t k = 0; k < kMaxTrackPlaces; ++k) {
    t.state.places.push_back(TrackPlace{4'000'000'000u - k * 1000u, w});
    w *= 0.7;
  }
  t.state.has_motion = true;
  t.state.motion = TrackMotion{712345.125, -4321.5, 1.25, -0.5, 36.0, 0.75, 1.0};
  t.state.has_anchor = true;
  t.state.anchor = Location{2, -1, 712340.5, -4319.25};
  return t;
}

TEST(TrackTokenTest, RoundTripsItsFieldsAndStaysWellUnderOneKibibyte) {
  const TrackToken t = FullToken();
  const std::string key = TrackKeyOf("model bytes");
  const std::string text = EncodeTrackToken(t, key);
  EXPECT_LT(text.size(), 400u);
  EXPECT_EQ(text.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_"),
            std::string::npos);
  StatusOr<TrackToken> back = ParseTrackToken(text);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->site, t.site);
  EXPECT_EQ(back->model_version, t.model_version);
  EXPECT_EQ(back->issued_at_ms, t.issued_at_ms);
  EXPECT_EQ(back->state.timestamp_ms, t.state.timestamp_ms);
  ASSERT_EQ(back->state.places.size(), t.state.places.size());
  double total = 0.0;
  for (const TrackPlace& p : t.state.places) total += p.weight;
  for (size_t k = 0; k < t.state.places.size(); ++k) {
    EXPECT_EQ(back->state.places[k].place, t.state.places[k].place);
    // Quantised to 1/16 nat: within 4 % of the weight, renormalised.
    EXPECT_NEAR(back->state.places[k].weight, t.state.places[k].weight / total,
                0.04 * t.state.places[k].weight / total);
  }
  ASSERT_TRUE(back->state.has_motion);
  EXPECT_NEAR(back->state.motion.x, t.state.motion.x, 1e-3);
  EXPECT_NEAR(back->state.motion.vy, t.state.motion.vy, 1e-3);
  ASSERT_TRUE(back->state.has_anchor);
  EXPECT_EQ(back->state.anchor.building, 2);
  EXPECT_EQ(back->state.anchor.floor, -1);
  EXPECT_NEAR(back->state.anchor.x, t.state.anchor.x, 1e-3);
  EXPECT_NEAR(back->state.anchor.y, t.state.anchor.y, 1e-3);
  EXPECT_TRUE(TrackTokenAuthentic(text, key));
  EXPECT_FALSE(TrackTokenAuthentic(text, TrackKeyOf("other model bytes")));
  // Encoding what was parsed gives the same text: every replica carries the same state on.
  EXPECT_EQ(EncodeTrackToken(*back, key), text);
}

// The token `body` (its format byte first) as a server signs it: HMAC-SHA256 truncated to 16 bytes.
std::string Signed(std::string body, const std::string& key) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()), reinterpret_cast<const unsigned char*>(body.data()),
       body.size(), digest, &length);
  body.append(reinterpret_cast<const char*>(digest), 16);
  return Base64UrlEncode(body);
}

// A server upgraded while a walk goes on reads the tokens the older servers issued: format 1, the
// same fields without the anchor. A format it does not know is refused.
TEST(TrackTokenTest, ReadsTokensOfTheFirstFormatWithoutAnAnchor) {
  const std::string key = TrackKeyOf("model bytes");
  TrackToken t = FullToken();
  t.state.has_anchor = false;
  std::string bytes;
  ASSERT_TRUE(Base64UrlDecode(EncodeTrackToken(t, key), &bytes));
  // Format 2 ends its body with the anchor's presence byte (0 here), then the MAC.
  std::string body = bytes.substr(0, bytes.size() - 16);
  ASSERT_EQ(body.back(), '\0');
  body.pop_back();
  body[0] = 1;
  const std::string first = Signed(body, key);
  StatusOr<TrackToken> back = ParseTrackToken(first);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(TrackTokenAuthentic(first, key));
  EXPECT_EQ(back->site, t.site);
  EXPECT_EQ(back->state.places.size(), t.state.places.size());
  EXPECT_TRUE(back->state.has_motion);
  EXPECT_FALSE(back->state.has_anchor);
  // Format 1 with an anchor block after it is not a format 1 token.
  std::string with_anchor = body;
  with_anchor.push_back('\0');
  EXPECT_FALSE(ParseTrackToken(Signed(with_anchor, key)).ok());
  body[0] = 3;
  StatusOr<TrackToken> unknown = ParseTrackToken(Signed(body, key));
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("token format 3"), std::string::npos);
}

TEST(TrackTokenTest, EveryAlteredCharacterIsRefusedOrFailsTheMac) {
  const std::string key = TrackKeyOf("model bytes");
  const std::string text = EncodeTrackToken(FullToken(), key);
  for (size_t i = 0; i < text.size(); ++i) {
    std::string altered = text;
    altered[i] = altered[i] == 'A' ? 'B' : 'A';
    StatusOr<TrackToken> parsed = ParseTrackToken(altered);
    if (parsed.ok()) {
      EXPECT_FALSE(TrackTokenAuthentic(altered, key)) << "character " << i;
    } else {
      EXPECT_EQ(parsed.status().code(), StatusCode::kInvalidArgument);
      EXPECT_NE(parsed.status().message().find("track_token"), std::string::npos);
    }
  }
}

TEST(TrackTokenTest, TruncatedTokensAreRefused) {
  const std::string key = TrackKeyOf("model bytes");
  const std::string text = EncodeTrackToken(FullToken(), key);
  for (size_t n = 0; n < text.size(); ++n) {
    const std::string cut = text.substr(0, n);
    StatusOr<TrackToken> parsed = ParseTrackToken(cut);
    EXPECT_TRUE(!parsed.ok() || !TrackTokenAuthentic(cut, key)) << "cut at " << n;
  }
}

TEST(TrackTokenTest, GarbageAndOversizedTextAreInvalidArguments) {
  for (const std::string& text : {std::string("not a token!"), std::string("AAAA"), std::string(2000, 'A')}) {
    StatusOr<TrackToken> parsed = ParseTrackToken(text);
    ASSERT_FALSE(parsed.ok()) << text.substr(0, 20);
    EXPECT_EQ(parsed.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(parsed.status().message().find("track_token"), std::string::npos);
  }
}

}  // namespace
}  // namespace fabloc
