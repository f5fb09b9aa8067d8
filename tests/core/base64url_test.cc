// Tests of the unpadded base64url that track and page tokens are written in.
#include "core/base64url.h"

#include <gtest/gtest.h>

#include <random>
#include <string>

namespace fabloc {
namespace {

TEST(Base64UrlTest, KnownVectorsOfRfc4648WithoutPadding) {
  EXPECT_EQ(Base64UrlEncode(""), "");
  EXPECT_EQ(Base64UrlEncode("f"), "Zg");
  EXPECT_EQ(Base64UrlEncode("fo"), "Zm8");
  EXPECT_EQ(Base64UrlEncode("foo"), "Zm9v");
  EXPECT_EQ(Base64UrlEncode("foob"), "Zm9vYg");
  EXPECT_EQ(Base64UrlEncode(std::string("\xfb\xff", 2)), "-_8");  // the URL-safe letters
}

TEST(Base64UrlTest, EveryByteStringOfEveryLengthRoundTrips) {
  std::mt19937 rng(7);
  for (size_t length = 0; length < 40; ++length) {
    std::string bytes(length, '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
    std::string decoded = "left over";
    ASSERT_TRUE(Base64UrlDecode(Base64UrlEncode(bytes), &decoded)) << length;
    EXPECT_EQ(decoded, bytes) << length;
  }
}

TEST(Base64UrlTest, RefusesCharactersOutsideTheAlphabet) {
  std::string out;
  EXPECT_FALSE(Base64UrlDecode("Zm9v+g", &out));  // standard base64's letter, not base64url's
  EXPECT_FALSE(Base64UrlDecode("Zm9vYg==", &out));  // padding is not written, so not read
  EXPECT_FALSE(Base64UrlDecode("Zm 9v", &out));
}

TEST(Base64UrlTest, OneSpellingPerByteString) {
  std::string out;
  ASSERT_TRUE(Base64UrlDecode("Zg", &out));
  EXPECT_EQ(out, "f");
  // "Zh" carries the same byte with non-zero unused bits: another spelling, refused.
  EXPECT_FALSE(Base64UrlDecode("Zh", &out));
  // A single character cannot hold a byte.
  EXPECT_FALSE(Base64UrlDecode("Z", &out));
}

}  // namespace
}  // namespace fabloc
