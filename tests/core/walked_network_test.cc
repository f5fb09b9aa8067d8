// The walked network: built from training walks, cut where a walk jumps, changes floor or pauses,
// stored and read back as polylines, and queried for the nearest walked point on a floor.
#include "core/walked_network.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace fabloc {
namespace {

using ::testing::HasSubstr;

LabelledScan Scan(int user, int64_t t, int floor, double x, double y) {
  LabelledScan s;
  s.location = Location{0, floor, x, y};
  s.user_id = user;
  s.timestamp = t;
  return s;
}

// User 1 walks the corridor y = 0 from x = 0 to 30 (1.5 m every 5 s); user 2 walks x = 30 from
// y = 0 to 15, then rides to floor 1 and walks on there.
std::vector<LabelledScan> TwoWalks() {
  std::vector<LabelledScan> scans;
  for (int k = 0; k <= 20; ++k) scans.push_back(Scan(1, 5 * k, 0, 1.5 * k, 0.0));
  for (int k = 0; k <= 10; ++k) scans.push_back(Scan(2, 5 * k, 0, 30.0, 1.5 * k));
  for (int k = 0; k <= 10; ++k) scans.push_back(Scan(2, 60 + 5 * k, 1, 30.0 + 1.5 * k, 15.0));
  return scans;
}

TEST(WalkedNetworkTest, ANearbyAnswerFindsTheCorridorWalkedOnItsFloor) {
  const WalkedNetwork network = WalkedNetwork::FromWalks(TwoWalks());
  Location on;
  ASSERT_TRUE(network.Nearest(Location{0, 0, 12.3, 2.0}, 4.0, &on));
  EXPECT_NEAR(on.x, 12.3, 1e-9);
  EXPECT_NEAR(on.y, 0.0, 1e-9);
  ASSERT_TRUE(network.Nearest(Location{0, 0, 27.0, 9.0}, 4.0, &on));
  EXPECT_NEAR(on.x, 30.0, 1e-9);
  EXPECT_NEAR(on.y, 9.0, 1e-9);
  // Floor 1 has only its own walk; the same spot on floor 0 is far from any.
  ASSERT_TRUE(network.Nearest(Location{0, 1, 36.0, 13.0}, 4.0, &on));
  EXPECT_NEAR(on.y, 15.0, 1e-9);
  EXPECT_FALSE(network.Nearest(Location{0, 0, 36.0, 13.0}, 4.0, &on));
  // Beyond the gate, or another building: nothing.
  EXPECT_FALSE(network.Nearest(Location{0, 0, 12.0, 5.0}, 4.0, &on));
  EXPECT_FALSE(network.Nearest(Location{1, 0, 12.0, 0.5}, 4.0, &on));
  EXPECT_FALSE(network.Nearest(Location{0, 0, std::numeric_limits<double>::quiet_NaN(), 0.0}, 4.0, &on));
}

TEST(WalkedNetworkTest, AStraightWalkKeepsItsEndsOnly) {
  const WalkedNetwork network = WalkedNetwork::FromWalks(TwoWalks());
  // Three straight polylines (the two floors of user 2 are apart): two points each.
  ASSERT_EQ(network.starts().size(), 3u);
  EXPECT_EQ(network.points().size(), 6u);
}

TEST(WalkedNetworkTest, AJumpAPauseOrAnotherFloorIsNoStep) {
  std::vector<LabelledScan> scans;
  for (int k = 0; k <= 4; ++k) scans.push_back(Scan(1, 5 * k, 0, 1.5 * k, 0.0));
  scans.push_back(Scan(1, 25, 0, 40.0, 0.0));   // 34 m in 5 s
  scans.push_back(Scan(1, 30, 0, 41.5, 0.0));
  scans.push_back(Scan(1, 90, 0, 41.5, 20.0));  // after a minute
  scans.push_back(Scan(1, 95, 0, 43.0, 20.0));
  const WalkedNetwork network = WalkedNetwork::FromWalks(scans);
  Location on;
  EXPECT_TRUE(network.Nearest(Location{0, 0, 3.0, 1.0}, 2.0, &on));
  EXPECT_FALSE(network.Nearest(Location{0, 0, 20.0, 0.5}, 2.0, &on)) << "no step across the jump";
  EXPECT_FALSE(network.Nearest(Location{0, 0, 41.5, 10.0}, 2.0, &on)) << "no step across the pause";
  EXPECT_TRUE(network.Nearest(Location{0, 0, 42.0, 19.0}, 2.0, &on));
  // A single scan, or none, walks nothing.
  EXPECT_TRUE(WalkedNetwork::FromWalks({Scan(1, 0, 0, 0.0, 0.0)}).empty());
  EXPECT_TRUE(WalkedNetwork::FromWalks({}).empty());
}

TEST(WalkedNetworkTest, PolylinesRoundTripAndMalformedOnesAreRefused) {
  const WalkedNetwork walked = WalkedNetwork::FromWalks(TwoWalks());
  auto again = WalkedNetwork::FromPolylines(walked.points(), walked.starts());
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  Location a, b;
  ASSERT_TRUE(walked.Nearest(Location{0, 0, 29.0, 4.0}, 4.0, &a));
  ASSERT_TRUE(again->Nearest(Location{0, 0, 29.0, 4.0}, 4.0, &b));
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  const Location p{0, 0, 0.0, 0.0}, q{0, 0, 5.0, 0.0};
  auto refused = [](StatusOr<WalkedNetwork> n) { return !n.ok() && n.status().code() == StatusCode::kInvalidArgument; };
  EXPECT_TRUE(refused(WalkedNetwork::FromPolylines({p}, {0})));                 // one point
  EXPECT_TRUE(refused(WalkedNetwork::FromPolylines({p, q, q}, {0, 2})));        // a polyline of one point
  EXPECT_TRUE(refused(WalkedNetwork::FromPolylines({p, q}, {1})));              // not starting at 0
  EXPECT_TRUE(refused(WalkedNetwork::FromPolylines({p, q}, {0, 7})));           // past the points
  EXPECT_TRUE(refused(WalkedNetwork::FromPolylines({p, q}, {})));               // points without a polyline
  EXPECT_TRUE(refused(WalkedNetwork::FromPolylines({p, Location{0, 1, 5.0, 0.0}}, {0})));  // two floors
  EXPECT_TRUE(refused(WalkedNetwork::FromPolylines({p, Location{0, 0, 1e9, 0.0}}, {0})));  // not a walk's step
  auto nan = WalkedNetwork::FromPolylines({p, Location{0, 0, std::numeric_limits<double>::quiet_NaN(), 0.0}}, {0});
  ASSERT_FALSE(nan.ok());
  EXPECT_THAT(nan.status().message(), HasSubstr("walked network: point 1"));
  EXPECT_TRUE(WalkedNetwork::FromPolylines({}, {}).ok());
}

}  // namespace
}  // namespace fabloc
