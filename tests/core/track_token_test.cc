// Track tokens: round trips, size bound, and refusal of altered, truncated or foreign tokens.
#include "core/track_token.h"

#include <gtest/gtest.h>

#include <string>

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
  EXPECT_TRUE(TrackTokenAuthentic(text, key));
  EXPECT_FALSE(TrackTokenAuthentic(text, TrackKeyOf("other model bytes")));
  // Encoding what was parsed gives the same text: every replica carries the same state on.
  EXPECT_EQ(EncodeTrackToken(*back, key), text);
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
