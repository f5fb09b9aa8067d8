// Tests of AccessPointPlaces (core/access_point_places.h): each access point's bitmap words hold
// exactly the places of its postings, against a plain set built from the postings, and its packed
// postings are the places' postings, place and level, in posting order.
#include "core/access_point_places.h"

#include <gtest/gtest.h>

#include <memory>
#include <set>
#include <utility>
#include <vector>

#include "core/site_model.h"
#include "core/site_model_impl.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

// A model of a synthetic site of `buildings`, `locations_per_floor` places a floor.
std::shared_ptr<const SiteModel> SyntheticModel(int buildings, int locations_per_floor) {
  testing::SyntheticSiteOptions site;
  site.buildings = buildings;
  site.locations_per_floor = locations_per_floor;
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  auto model = SiteModel::Train(testing::MakeSyntheticSite(site), options);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  return model.ok() ? *model : nullptr;
}

TEST(AccessPointPlacesTest, WordsHoldExactlyEachAccessPointsPlaces) {
  // More than 64 places per building: words of several places.
  const std::shared_ptr<const SiteModel> model = SyntheticModel(3, 30);
  ASSERT_NE(model, nullptr);
  const PlaceDatabase& places = model->impl().places;
  const AccessPointPlaces words(places);
  ASSERT_GT(places.num_places(), 128u);
  for (uint32_t ap = 0; ap < places.num_aps(); ++ap) {
    std::set<uint32_t> expected;
    for (uint32_t j = places.posting_begin(ap); j < places.posting_end(ap); ++j) {
      if (places.posting_entry()[j] < places.num_places()) expected.insert(places.posting_entry()[j]);
    }
    std::set<uint32_t> got;
    for (uint32_t w = words.begin(ap); w < words.end(ap); ++w) {
      if (w > words.begin(ap)) {
        EXPECT_LT(words.word_index()[w - 1], words.word_index()[w]) << "ap " << ap;
      }
      EXPECT_NE(words.word_bits()[w], 0u);
      for (uint32_t b = 0; b < 64; ++b) {
        if (words.word_bits()[w] >> b & 1) got.insert(words.word_index()[w] * 64 + b);
      }
    }
    EXPECT_EQ(got, expected) << "ap " << ap;
  }
}

TEST(AccessPointPlacesTest, PackedPostingsAreThePlacesPostingsInOrder) {
  const std::shared_ptr<const SiteModel> model = SyntheticModel(2, 40);
  ASSERT_NE(model, nullptr);
  const PlaceDatabase& places = model->impl().places;
  const AccessPointPlaces postings(places);
  ASSERT_NE(postings.packed(), nullptr);
  size_t samples_left_out = 0;
  for (uint32_t ap = 0; ap < places.num_aps(); ++ap) {
    std::vector<std::pair<uint32_t, uint32_t>> expected, got;
    for (uint32_t j = places.posting_begin(ap); j < places.posting_end(ap); ++j) {
      if (places.posting_entry()[j] < places.num_places()) {
        expected.emplace_back(places.posting_entry()[j], places.posting_level()[j]);
      } else {
        ++samples_left_out;
      }
    }
    for (uint32_t j = postings.packed_begin(ap); j < postings.packed_end(ap); ++j) {
      got.emplace_back(postings.packed()[j] >> 8, postings.packed()[j] & 0xFF);
    }
    EXPECT_EQ(got, expected) << "ap " << ap;
  }
  EXPECT_GT(samples_left_out, 0u);  // the samples' postings exist and are not among the packed ones
}

}  // namespace
}  // namespace fabloc
