// Training scans' walking directions: from the scans around each one on its own track and floor.
#include "core/track_headings.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace fabloc {
namespace {

LabelledScan At(int user, int64_t t, double x, double y, int floor = 0) {
  LabelledScan s;
  s.location = Location{0, floor, x, y};
  s.user_id = user;
  s.phone_id = 1;
  s.timestamp = t;
  return s;
}

TEST(TrackHeadingsTest, EachScanFacesFromTheScanBeforeToTheScanAfter) {
  // User 1 walks +x then turns to +y; user 2 walks -x, listed out of time order.
  const std::vector<LabelledScan> scans{At(1, 0, 0, 0),  At(1, 5, 1.5, 0), At(1, 10, 3, 0), At(1, 15, 3, 1.5),
                                        At(2, 10, 7, 0), At(2, 0, 10, 0),  At(2, 5, 8.5, 0)};
  const std::vector<float> h = ScanHeadings(scans);
  ASSERT_EQ(h.size(), scans.size());
  EXPECT_NEAR(h[0], 0.0, 1e-6);
  EXPECT_NEAR(h[1], 0.0, 1e-6);
  EXPECT_NEAR(h[2], std::atan2(1.5, 1.5), 1e-6);  // the turn: from the scan before to the one after
  EXPECT_NEAR(h[3], M_PI / 2, 1e-6);
  for (size_t i : {4, 5, 6}) EXPECT_NEAR(std::abs(h[i]), M_PI, 1e-6) << i;
}

TEST(TrackHeadingsTest, ALoneScanAStandingOneAndAFloorChangeHaveNone) {
  const std::vector<LabelledScan> scans{
      At(1, 0, 0, 0),                                     // alone: the next scan is past the track gap
      At(1, 1000, 5, 5), At(1, 1005, 5.1, 5),             // standing: under 0.3 m between its neighbours
      At(2, 0, 0, 0, 0), At(2, 5, 0, 0, 1)};              // each alone on its floor
  const std::vector<float> h = ScanHeadings(scans);
  EXPECT_FALSE(HasHeading(h[0]));
  EXPECT_FALSE(HasHeading(h[1]));
  EXPECT_FALSE(HasHeading(h[2]));
  EXPECT_FALSE(HasHeading(h[3]));
  EXPECT_FALSE(HasHeading(h[4]));
}

}  // namespace
}  // namespace fabloc
