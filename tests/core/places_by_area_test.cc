// Tests of PlacesByArea (core/places_by_area.h): each building's and floor's list is exactly its
// places, in increasing order, and an unknown building or floor has none.
#include "core/places_by_area.h"

#include <gtest/gtest.h>

#include <vector>

#include "core/site_model.h"
#include "core/site_model_impl.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

TEST(PlacesByAreaTest, ListsEachBuildingsAndFloorsPlacesInOrder) {
  testing::SyntheticSiteOptions site;
  site.buildings = 3;
  site.floors = 3;
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  auto model = SiteModel::Train(testing::MakeSyntheticSite(site), options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const PlaceDatabase& places = (*model)->impl().places;
  const PlacesByArea areas(places);
  const auto& floors = places.floors();
  ASSERT_EQ(floors.size(), 9u);
  for (uint32_t f = 0; f < floors.size(); ++f) {
    std::vector<uint32_t> expected;
    for (uint32_t p = 0; p < places.num_places(); ++p) {
      if (places.floor_of_place()[p] == f) expected.push_back(p);
    }
    const auto [first, last] = areas.OfFloor(f);
    EXPECT_EQ(std::vector<uint32_t>(first, last), expected) << "floor index " << f;
  }
  for (int32_t b = 0; b < 3; ++b) {
    std::vector<uint32_t> expected;
    for (uint32_t p = 0; p < places.num_places(); ++p) {
      if (places.location(p).building == b) expected.push_back(p);
    }
    ASSERT_FALSE(expected.empty());
    const auto [first, last] = areas.OfBuilding(b);
    EXPECT_EQ(std::vector<uint32_t>(first, last), expected) << "building " << b;
  }
  const auto none = areas.OfBuilding(7);
  EXPECT_EQ(none.first, none.second);
  const auto no_floor = areas.OfFloor(static_cast<uint32_t>(floors.size()));
  EXPECT_EQ(no_floor.first, no_floor.second);
}

}  // namespace
}  // namespace fabloc
