// Tests of AccessPointPlaces (core/access_point_places.h): each access point's bitmap words hold
// exactly the places of its postings, against a plain set built from the postings, and its level
// runs hold the places' postings, each place once at its level, in increasing order within a run.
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

TEST(AccessPointPlacesTest, LevelRunsHoldThePlacesPostingsByLevel) {
  const std::shared_ptr<const SiteModel> model = SyntheticModel(2, 40);
  ASSERT_NE(model, nullptr);
  const PlaceDatabase& places = model->impl().places;
  const AccessPointPlaces postings(places);
  size_t samples_left_out = 0, runs = 0;
  for (uint32_t ap = 0; ap < places.num_aps(); ++ap) {
    std::set<std::pair<uint32_t, uint32_t>> expected, got;
    for (uint32_t j = places.posting_begin(ap); j < places.posting_end(ap); ++j) {
      if (places.posting_entry()[j] < places.num_places()) {
        expected.emplace(places.posting_entry()[j], places.posting_level()[j]);
      } else {
        ++samples_left_out;
      }
    }
    size_t count = 0;
    for (uint32_t r = postings.runs_begin(ap); r < postings.runs_end(ap); ++r) {
      const AccessPointPlaces::LevelRun& run = postings.runs()[r];
      ASSERT_LT(run.begin, run.end) << "ap " << ap << " run " << r;
      if (r > postings.runs_begin(ap)) {
        EXPECT_LT(postings.runs()[r - 1].level, run.level) << "ap " << ap;
        EXPECT_EQ(postings.runs()[r - 1].end, run.begin) << "ap " << ap;
      }
      for (uint32_t j = run.begin; j < run.end; ++j) {
        if (j > run.begin) {
          EXPECT_LT(postings.run_places()[j - 1], postings.run_places()[j]) << "ap " << ap;
        }
        got.emplace(postings.run_places()[j], run.level);
        ++count;
      }
      ++runs;
    }
    EXPECT_EQ(count, expected.size()) << "ap " << ap << ": each place once";
    EXPECT_EQ(got, expected) << "ap " << ap;
  }
  EXPECT_GT(runs, places.num_aps()) << "several levels an access point";
  EXPECT_GT(samples_left_out, 0u);  // the samples' postings exist and are not among the runs
}

}  // namespace
}  // namespace fabloc
