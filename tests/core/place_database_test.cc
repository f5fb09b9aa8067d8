// Tests of PlaceDatabase's floors (core/place_database.h): each place's floor index, and each
// building's floor indices (FloorsOf), which the answer weighs instead of every floor of the site.
#include "core/place_database.h"

#include <gtest/gtest.h>

#include <utility>
#include <vector>

namespace fabloc {
namespace {

// Places whose buildings and floors interleave, so that a building's floor indices are not a run.
PlaceDatabase InterleavedFloors() {
  const std::vector<std::pair<int32_t, int32_t>> at = {{7, 0}, {2, 1}, {7, 2}, {7, 0}, {2, 0}, {9, 3}, {2, 1}};
  std::vector<EncodedScan> scans;
  std::vector<Location> locations;
  for (size_t i = 0; i < at.size(); ++i) {
    EncodedScan scan;
    scan.levels.push_back(ApLevel{static_cast<uint32_t>(i % 3), 2});
    scans.push_back(scan);
    locations.push_back(Location{at[i].first, at[i].second, static_cast<double>(i), 0.0});
  }
  return PlaceDatabase::Build(scans, std::move(locations), {}, 3);
}

TEST(PlaceDatabaseTest, FloorsOfListsEachBuildingsFloorIndicesInIncreasingOrder) {
  const PlaceDatabase places = InterleavedFloors();
  const auto& floors = places.floors();
  ASSERT_EQ(floors.size(), 5u);  // (7,0) (2,1) (7,2) (2,0) (9,3), in order of first appearance
  for (uint32_t p = 0; p < places.num_places(); ++p) {
    const Location& l = places.location(p);
    EXPECT_EQ(floors[places.floor_of_place()[p]], std::make_pair(l.building, l.floor)) << "place " << p;
  }
  for (int32_t building : {2, 7, 9}) {
    std::vector<uint32_t> expected;
    for (uint32_t f = 0; f < floors.size(); ++f) {
      if (floors[f].first == building) expected.push_back(f);
    }
    const auto [first, last] = places.FloorsOf(building);
    EXPECT_EQ(std::vector<uint32_t>(first, last), expected) << "building " << building;
  }
  const auto [first, last] = places.FloorsOf(3);
  EXPECT_EQ(first, last) << "a building without places has no floors";
}

}  // namespace
}  // namespace fabloc
