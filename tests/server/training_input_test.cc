// Tests of TrainingInput: the header rules of a Train stream, scan numbering across batches, and
// the upload limits (scans and readings per training, readings of all uploads in progress), with
// small limits so nothing big is built.
#include "server/training_input.h"

#include <memory>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace fabloc::server {
namespace {

using ::testing::HasSubstr;

v1::TrainRequest Batch(int scans, int readings_per_scan) {
  v1::TrainRequest m;
  for (int s = 0; s < scans; ++s) {
    v1::LabelledScan* scan = m.add_scans();
    for (int r = 0; r < readings_per_scan; ++r) {
      v1::Reading* reading = scan->add_readings();
      reading->set_bssid("ap-" + std::to_string(r));
      reading->set_rssi_dbm(-50 - r);
    }
  }
  return m;
}

v1::TrainRequest Header(const std::string& site) {
  v1::TrainRequest m;
  m.mutable_header()->set_site(site);
  return m;
}

TEST(TrainingInputTest, FirstMessageMustCarryTheHeader) {
  TrainingInput input;
  Status s = input.AddMessage(Batch(2, 1));
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("header"));
}

TEST(TrainingInputTest, ScansAreNumberedAcrossBatches) {
  TrainingInput input;
  ASSERT_TRUE(input.AddMessage(Header("campus")).ok());
  ASSERT_TRUE(input.AddMessage(Batch(3, 2)).ok());
  v1::TrainRequest bad = Batch(2, 2);
  bad.mutable_scans(1)->mutable_readings(1)->set_rssi_dbm(5.0);
  Status s = input.AddMessage(bad);
  EXPECT_THAT(s.message(), HasSubstr("scans[4].readings[1].rssi_dbm"));
}

TEST(TrainingInputTest, AnotherSiteInALaterHeaderIsRefused) {
  TrainingInput input;
  ASSERT_TRUE(input.AddMessage(Header("campus")).ok());
  EXPECT_TRUE(input.AddMessage(Header("campus")).ok()) << "repeating the same site is harmless";
  Status s = input.AddMessage(Header("annex"));
  EXPECT_THAT(s.message(), HasSubstr("differs from the stream's site 'campus'"));
}

TEST(TrainingInputTest, ScanLimitCountsEveryBatch) {
  TrainingInput input(TrainingLimits{.max_scans = 5, .max_readings = 1000});
  ASSERT_TRUE(input.AddMessage(Header("campus")).ok());
  ASSERT_TRUE(input.AddMessage(Batch(3, 1)).ok());
  ASSERT_TRUE(input.AddMessage(Batch(2, 1)).ok());
  Status s = input.AddMessage(Batch(1, 1));
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("more than 5 scans"));
}

TEST(TrainingInputTest, ReadingLimitBoundsWideScans) {
  TrainingInput input(TrainingLimits{.max_scans = 1000, .max_readings = 100});
  ASSERT_TRUE(input.AddMessage(Header("campus")).ok());
  ASSERT_TRUE(input.AddMessage(Batch(2, 50)).ok());
  Status s = input.AddMessage(Batch(1, 1));
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("more than 100 readings"));

  TrainingInput parsed(TrainingLimits{.max_scans = 1000, .max_readings = 10});
  std::vector<LabelledScan> scans(3);
  for (LabelledScan& scan : scans) {
    for (int r = 0; r < 4; ++r) scan.readings.push_back({"ap-" + std::to_string(r), -60});
  }
  EXPECT_THAT(parsed.AddScans(std::move(scans)).message(), HasSubstr("more than 10 readings"))
      << "scans parsed from CSV count too";
}

TEST(TrainingInputTest, UploadsInProgressAreBoundedTogether) {
  const TrainingLimits limits{.max_scans = 1000, .max_readings = 100, .max_pending_readings = 150};
  const size_t baseline = TrainingInput::PendingReadings();
  auto first = std::make_unique<TrainingInput>(limits);
  ASSERT_TRUE(first->AddMessage(Header("campus")).ok());
  ASSERT_TRUE(first->AddMessage(Batch(10, 10)).ok());
  EXPECT_EQ(TrainingInput::PendingReadings(), baseline + 100);

  TrainingInput second(limits);
  ASSERT_TRUE(second.AddMessage(Header("annex")).ok());
  Status s = second.AddMessage(Batch(6, 10));
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted) << s.ToString();
  EXPECT_THAT(s.message(), HasSubstr("retry later"));

  TrainingInput moved = std::move(*first);  // the readings move with the scans
  first.reset();
  EXPECT_EQ(TrainingInput::PendingReadings(), baseline + 100);
  { TrainingInput gone = std::move(moved); }
  EXPECT_EQ(TrainingInput::PendingReadings(), baseline);
  EXPECT_TRUE(second.AddMessage(Batch(6, 10)).ok()) << "room again once the first upload is gone";
}

}  // namespace
}  // namespace fabloc::server
