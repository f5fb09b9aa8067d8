// Tests of the feature encoding: bin options, thermometer levels at and around every threshold,
// readings at or above the top threshold staying within their own access point, unknown BSSIDs
// counted, and bad readings refused naming the BSSID.
#include "core/features.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numeric>

namespace fabloc {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

FeatureEncoder Encoder(double width = 5.0, std::vector<std::string> bssids = {"a", "b", "c"}) {
  BinOptions bins;
  bins.width_dbm = width;
  return FeatureEncoder(Vocabulary(std::move(bssids)), bins);
}

std::vector<uint32_t> Range(uint32_t first, uint32_t count) {
  std::vector<uint32_t> v(count);
  std::iota(v.begin(), v.end(), first);
  return v;
}

TEST(BinOptionsTest, DerivesThePapersBinCounts) {
  BinOptions five;
  five.width_dbm = 5.0;
  BinOptions ten;
  ten.width_dbm = 10.0;
  EXPECT_EQ(five.ResolvedCount(), 22);
  EXPECT_EQ(ten.ResolvedCount(), 11);
  BinOptions explicit_count;
  explicit_count.count = 4;
  EXPECT_EQ(explicit_count.ResolvedCount(), 4);
  EXPECT_TRUE(five.Validate().ok());
  EXPECT_TRUE(ten.Validate().ok());
}

TEST(BinOptionsTest, RejectsUnusableOptionsNamingTheField) {
  BinOptions zero_width;
  zero_width.width_dbm = 0.0;
  EXPECT_THAT(zero_width.Validate().message(), HasSubstr("width_dbm"));
  BinOptions positive_lower;
  positive_lower.lower_dbm = 3.0;
  EXPECT_THAT(positive_lower.Validate().message(), HasSubstr("lower_dbm"));
  BinOptions nan_lower;
  nan_lower.lower_dbm = std::nan("");
  EXPECT_EQ(nan_lower.Validate().code(), StatusCode::kInvalidArgument);
  BinOptions too_many;
  too_many.count = 300;
  EXPECT_THAT(too_many.Validate().message(), HasSubstr("count"));
  BinOptions derived_too_many;
  derived_too_many.lower_dbm = -200.0;
  derived_too_many.width_dbm = 0.5;  // 400 bins
  EXPECT_EQ(derived_too_many.Validate().code(), StatusCode::kInvalidArgument);
}

TEST(FeatureEncoderTest, LevelIsTheNumberOfThresholdsReached) {
  const FeatureEncoder enc = Encoder(5.0);
  EXPECT_EQ(enc.bins_per_ap(), 22);
  EXPECT_EQ(enc.num_features(), 66u);
  EXPECT_EQ(enc.Level(-130.0), 0);
  EXPECT_EQ(enc.Level(-110.01), 0);
  EXPECT_EQ(enc.Level(-110.0), 1);  // thresholds are inclusive
  EXPECT_EQ(enc.Level(-105.01), 1);
  EXPECT_EQ(enc.Level(-105.0), 2);
  EXPECT_EQ(enc.Level(-87.0), 5);  // -90 is threshold 4 (0-based), -85 is not reached
  EXPECT_EQ(enc.Level(-5.01), 21);
  EXPECT_EQ(enc.Level(-5.0), 22);  // the top threshold
  EXPECT_EQ(enc.Level(0.0), 22);
  EXPECT_EQ(enc.Level(25.0), 22);
  // Every threshold of both of the paper's widths, approached from below and reached.
  for (double width : {5.0, 10.0}) {
    const FeatureEncoder e = Encoder(width);
    for (int b = 0; b < e.bins_per_ap(); ++b) {
      const double t = -110.0 + b * width;
      EXPECT_EQ(e.Level(t), b + 1) << "width " << width << " threshold " << t;
      EXPECT_EQ(e.Level(t - 0.001), b) << "width " << width << " threshold " << t;
    }
  }
}

TEST(FeatureEncoderTest, ThermometerSetsEveryLowerBin) {
  const FeatureEncoder enc = Encoder(5.0);
  auto scan = enc.Encode({{"b", -87.0}});
  ASSERT_TRUE(scan.ok());
  EXPECT_EQ(enc.SetFeatures(*scan), Range(22, 5));
  auto ten = Encoder(10.0).Encode({{"c", -70.0}});
  ASSERT_TRUE(ten.ok());
  EXPECT_EQ(Encoder(10.0).SetFeatures(*ten), Range(22, 5));  // c is AP 2: bins 22..26 at -110..-70
}

// The paper's code spilled a 0 dBm reading into the next access point's first bin.
TEST(FeatureEncoderTest, ReadingAtOrAboveTheTopSetsOnlyItsOwnAccessPoint) {
  for (double width : {5.0, 10.0}) {
    const FeatureEncoder enc = Encoder(width);
    const uint32_t k = static_cast<uint32_t>(enc.bins_per_ap());
    for (double rssi : {-110.0 + (k - 1) * width, -1.0, 0.0, 0.5, 12.0}) {
      SCOPED_TRACE("width " + std::to_string(width) + " rssi " + std::to_string(rssi));
      auto first = enc.Encode({{"a", rssi}});
      ASSERT_TRUE(first.ok());
      EXPECT_EQ(enc.SetFeatures(*first), Range(0, k));
      auto middle = enc.Encode({{"b", rssi}});
      ASSERT_TRUE(middle.ok());
      EXPECT_EQ(enc.SetFeatures(*middle), Range(k, k));
      auto last = enc.Encode({{"c", rssi}});  // the last AP must not run past the feature space
      ASSERT_TRUE(last.ok());
      EXPECT_EQ(enc.SetFeatures(*last), Range(2 * k, k));
    }
  }
}

TEST(FeatureEncoderTest, LevelsAreSortedByAccessPointAndUnheardOnesDropped) {
  const FeatureEncoder enc = Encoder(5.0);
  auto scan = enc.Encode({{"c", -50.0}, {"a", -120.0}, {"b", -110.0}});
  ASSERT_TRUE(scan.ok());
  ASSERT_EQ(scan->levels.size(), 2u);  // a is below the lowest threshold
  EXPECT_EQ(scan->levels[0].ap, 1u);
  EXPECT_EQ(scan->levels[0].level, 1);
  EXPECT_EQ(scan->levels[1].ap, 2u);
  EXPECT_EQ(scan->levels[1].level, 13);
  EXPECT_EQ(scan->known_readings, 3);
  EXPECT_EQ(scan->unknown_bssids, 0);
  std::vector<uint32_t> expected = {22};
  for (uint32_t f = 44; f < 57; ++f) expected.push_back(f);
  EXPECT_EQ(enc.SetFeatures(*scan), expected);
}

TEST(FeatureEncoderTest, UnknownBssidsAreCountedAndIgnored) {
  const FeatureEncoder enc = Encoder(5.0);
  auto scan = enc.Encode({{"zz", -40.0}, {"a", -60.0}, {"yy", -70.0}, {"A", -50.0}});
  ASSERT_TRUE(scan.ok());
  EXPECT_EQ(scan->unknown_bssids, 3);  // BSSIDs are compared exactly: "A" is not "a"
  EXPECT_EQ(scan->known_readings, 1);
  ASSERT_EQ(scan->levels.size(), 1u);
  EXPECT_EQ(scan->levels[0].ap, 0u);
  auto empty = enc.Encode({});
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->levels.empty());
  EXPECT_EQ(empty->unknown_bssids, 0);
}

TEST(FeatureEncoderTest, NonFiniteRssiIsRejectedNamingTheReading) {
  const FeatureEncoder enc = Encoder(5.0);
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity(),
                     -std::numeric_limits<double>::infinity()}) {
    auto scan = enc.Encode({{"a", -50.0}, {"b", bad}});
    EXPECT_EQ(scan.status().code(), StatusCode::kInvalidArgument);
    EXPECT_THAT(scan.status().message(), HasSubstr("readings[1]"));
    EXPECT_THAT(scan.status().message(), HasSubstr("\"b\""));
  }
  // Unknown BSSIDs are checked too: a NaN is a broken client whatever it heard.
  EXPECT_EQ(enc.Encode({{"unknown", std::nan("")}}).status().code(), StatusCode::kInvalidArgument);
}

TEST(FeatureEncoderTest, DuplicateBssidIsRejectedNamingIt) {
  const FeatureEncoder enc = Encoder(5.0);
  auto dup = enc.Encode({{"b", -50.0}, {"a", -60.0}, {"b", -70.0}});
  EXPECT_EQ(dup.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(dup.status().message(), HasSubstr("\"b\""));
  // Also when one of the readings is too weak to set any bin.
  EXPECT_EQ(enc.Encode({{"c", -130.0}, {"c", -60.0}}).status().code(), StatusCode::kInvalidArgument);
}

TEST(VocabularyTest, FindsIndicesAndMissesUnknownBssids) {
  Vocabulary v({"x", "y"});
  EXPECT_EQ(v.size(), 2u);
  EXPECT_EQ(v.Find("x"), 0);
  EXPECT_EQ(v.Find("y"), 1);
  EXPECT_EQ(v.Find("z"), -1);
  EXPECT_EQ(v.Find(""), -1);
}

TEST(VocabularyTest, FromScansIsEveryHeardBssidSortedOnce) {
  std::vector<LabelledScan> scans(3);
  scans[0].readings = {{"m", -50.0}, {"b", -60.0}};
  scans[1].readings = {{"b", -70.0}, {"z", -80.0}};
  scans[2].readings = {{"a", -120.0}};  // listed even if too weak to set a bin
  EXPECT_THAT(VocabularyFromScans(scans).bssids(), ElementsAre("a", "b", "m", "z"));
}

}  // namespace
}  // namespace fabloc
