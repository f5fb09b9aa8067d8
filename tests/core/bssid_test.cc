// Tests of the canonical BSSID spelling and of its use by the vocabulary and the model file: every
// MAC-48 spelling finds the same access point, other names stay exactly as given.
#include "core/bssid.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cctype>

#include "core/features.h"
#include "core/site_model.h"

namespace fabloc {
namespace {

TEST(BssidTest, EveryMac48SpellingBecomesLowerCaseWithColons) {
  for (const char* spelling : {"aa:bb:cc:00:00:01", "AA:BB:CC:00:00:01", "Aa:bB:cC:00:00:01",
                               "aa-bb-cc-00-00-01", "AA-BB-CC-00-00-01", "aabbcc000001",
                               "AABBCC000001"}) {
    EXPECT_EQ(CanonicalBssid(spelling), "aa:bb:cc:00:00:01") << spelling;
    EXPECT_EQ(NeedsCanonicalBssid(spelling), std::string(spelling) != "aa:bb:cc:00:00:01")
        << spelling;
  }
}

TEST(BssidTest, OtherNamesAreKeptAsGiven) {
  for (const char* name : {"WAP001", "wap001", "", "aa:bb:cc:00:00", "aa:bb:cc:00:00:01:02",
                           "aa:bb-cc:00:00:01", "gg:bb:cc:00:00:01", "aabbcc00000g",
                           "aa.bb.cc.00.00.01", "AABBCC0000011", "Lab AP 3"}) {
    EXPECT_EQ(CanonicalBssid(name), name) << name;
    EXPECT_FALSE(NeedsCanonicalBssid(name)) << name;
  }
}

TEST(BssidTest, TheVocabularyFindsAnAccessPointUnderAnySpelling) {
  Vocabulary vocabulary({"AA:BB:CC:00:00:01", "WAP001"});
  EXPECT_EQ(vocabulary.bssids()[0], "aa:bb:cc:00:00:01");
  EXPECT_EQ(vocabulary.Find("aa:bb:cc:00:00:01"), 0);
  EXPECT_EQ(vocabulary.Find("AA-BB-CC-00-00-01"), 0);
  EXPECT_EQ(vocabulary.Find("aabbcc000001"), 0);
  EXPECT_EQ(vocabulary.Find("WAP001"), 1);
  EXPECT_EQ(vocabulary.Find("wap001"), -1) << "names that are not MAC-48 are case-sensitive";
}

TEST(BssidTest, TrainingMergesSpellingsAndAScanMayNotNameOneAccessPointTwice) {
  std::vector<LabelledScan> scans;
  for (int i = 0; i < 6; ++i) {
    LabelledScan scan;
    // One phone writes upper case, another lower case with dashes: one access point.
    scan.readings = {{i % 2 ? "AA:BB:CC:00:00:01" : "aa-bb-cc-00-00-01", -50.0 - i},
                     {"WAP002", -70.0}};
    scan.location = Location{0, i % 2, 1.0 * i, 2.0 * i};
    scan.user_id = i % 3;
    scans.push_back(scan);
  }
  EXPECT_EQ(VocabularyFromScans(scans).size(), 2u);
  FeatureEncoder encoder(VocabularyFromScans(scans), BinOptions{});
  auto twice = encoder.Encode({{"aa:bb:cc:00:00:01", -50.0}, {"AABBCC000001", -51.0}});
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("aa:bb:cc:00:00:01"), std::string::npos);
  auto once = encoder.Encode({{"AA-BB-CC-00-00-01", -50.0}});
  ASSERT_TRUE(once.ok());
  EXPECT_EQ(once->known_readings, 1);
}

// A model file written before BSSIDs had one spelling holds upper-case names; it still loads, and
// answers scans in any spelling. The vocabulary stays plain text in the file.
TEST(BssidTest, AnOldModelFileWithUpperCaseNamesLoadsAndAnswersEverySpelling) {
  std::vector<LabelledScan> scans;
  for (int i = 0; i < 12; ++i) {
    LabelledScan scan;
    scan.readings = {{"aa:bb:cc:00:00:01", -40.0 - 4 * i}, {"aa:bb:cc:00:00:02", -90.0 + 4 * i}};
    scan.location = Location{0, 0, 1.0 * i, 0.0};
    scan.user_id = i % 3;
    scans.push_back(scan);
  }
  TrainOptions options;
  options.detector = DetectorParams{};
  options.threads = 1;
  auto model = SiteModel::Train(scans, options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  std::string bytes = (*model)->Serialize();
  for (const char* name : {"aa:bb:cc:00:00:01", "aa:bb:cc:00:00:02"}) {
    const size_t at = bytes.find(name);
    ASSERT_NE(at, std::string::npos) << "the vocabulary is not readable text in the file";
    for (size_t i = at; i < at + 17; ++i) bytes[i] = static_cast<char>(std::toupper(bytes[i]));
  }
  // The trailer is the CRC-32 of everything before it (docs/model-format.md).
  const uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()),
                          static_cast<uInt>(bytes.size() - 4));
  for (int i = 0; i < 4; ++i) bytes[bytes.size() - 4 + i] = static_cast<char>((crc >> (8 * i)) & 0xff);
  ASSERT_NE(bytes.find("AA:BB:CC:00:00:01"), std::string::npos);

  auto old = SiteModel::Deserialize(bytes, "old.fabloc");
  ASSERT_TRUE(old.ok()) << old.status().ToString();
  EXPECT_EQ((*old)->encoder().vocabulary().bssids()[0], "aa:bb:cc:00:00:01");
  for (const char* spelling : {"aa:bb:cc:00:00:01", "AA:BB:CC:00:00:01", "aa-bb-cc-00-00-01"}) {
    auto answer = (*old)->Localize({{spelling, -44.0}}, LocalizeOptions{});
    ASSERT_TRUE(answer.ok()) << answer.status().ToString();
    EXPECT_EQ(answer->known_readings, 1) << spelling;
  }
}

}  // namespace
}  // namespace fabloc
