// The fast engine against the reference engine, and the per-feature model against its definition.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include "core/chow_liu.h"
#include "core/csv_dataset.h"
#include "core/likelihood_tables.h"
#include "core/site_model.h"
#include "core/site_model_impl.h"
#include "core/training_split.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

std::map<uint32_t, double> AllLogLikelihoods(const SiteModel& model, const std::vector<Reading>& readings,
                                             EngineKind engine) {
  LocalizeOptions options;
  options.engine = engine;
  options.answer = AnswerMode::kTop1;
  options.top_k = static_cast<int>(model.info().places);
  auto result = model.Localize(readings, options);
  EXPECT_TRUE(result.ok()) << result.status().ToString();
  std::map<uint32_t, double> out;
  if (result.ok())
    for (const PlaceMatch& m : result->matches) out[m.place_id] = m.log_likelihood;
  return out;
}

void ExpectEnginesAgree(const SiteModel& model, const std::vector<Reading>& readings) {
  auto fast = AllLogLikelihoods(model, readings, EngineKind::kFast);
  auto reference = AllLogLikelihoods(model, readings, EngineKind::kReference);
  ASSERT_EQ(fast.size(), model.info().places);
  ASSERT_EQ(fast.size(), reference.size());
  for (const auto& [place, ll] : reference) {
    ASSERT_TRUE(std::isfinite(ll));
    EXPECT_NEAR(fast[place], ll, 1e-9 * std::abs(ll)) << "place " << place;
  }
}

// top_k asks for the k most likely places, most likely first, ties to the lower place id: the
// first k of every place ranked by its log-likelihood, whatever k.
TEST(InferenceTest, TopMatchesAreTheMostLikelyPlacesInOrder) {
  testing::SyntheticSiteOptions site;
  site.seed = 3;
  auto scans = testing::MakeSyntheticSite(site);
  TrainOptions options;
  options.detector = DetectorParams{0.4, 0.002};
  auto model = SiteModel::Train(scans, options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const int places = static_cast<int>((*model)->info().places);
  ASSERT_GT(places, 12);
  for (size_t q = 0; q < scans.size(); q += scans.size() / 7) {
    LocalizeOptions every;
    every.answer = AnswerMode::kTop1;
    every.top_k = places;
    auto all = (*model)->Localize(scans[q].readings, every);
    ASSERT_TRUE(all.ok()) << all.status().ToString();
    std::vector<PlaceMatch> ranked = all->matches;
    ASSERT_EQ(ranked.size(), static_cast<size_t>(places));
    std::sort(ranked.begin(), ranked.end(), [](const PlaceMatch& a, const PlaceMatch& b) {
      return a.log_likelihood > b.log_likelihood || (a.log_likelihood == b.log_likelihood && a.place_id < b.place_id);
    });
    for (int k : {1, 3, 12, places + 5}) {
      LocalizeOptions some = every;
      some.top_k = k;
      auto top = (*model)->Localize(scans[q].readings, some);
      ASSERT_TRUE(top.ok()) << top.status().ToString();
      ASSERT_EQ(top->matches.size(), static_cast<size_t>(std::min(k, places))) << "k " << k;
      for (size_t r = 0; r < top->matches.size(); ++r) {
        EXPECT_EQ(top->matches[r].place_id, ranked[r].place_id) << "scan " << q << ", k " << k << ", rank " << r;
      }
    }
  }
}

TEST(InferenceTest, FastEqualsReferenceOnRandomModels) {
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    testing::SyntheticSiteOptions site;
    site.seed = seed;
    site.aps_per_floor = 4 + static_cast<int>(seed);
    auto scans = testing::MakeSyntheticSite(site);
    TrainOptions options;
    options.detector = DetectorParams{0.2 + 0.15 * seed, 0.001 * seed};
    options.bins.width_dbm = seed % 2 ? 5.0 : 10.0;
    options.split.seed = seed;
    auto model = SiteModel::Train(scans, options);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    std::mt19937_64 rng(seed);
    for (int q = 0; q < 5; ++q) {
      std::vector<Reading> readings = scans[rng() % scans.size()].readings;
      for (auto& r : readings) r.rssi_dbm += static_cast<double>(rng() % 11) - 5.0;
      readings.push_back({"never-seen", -50.0});
      ExpectEnginesAgree(**model, readings);
    }
    ExpectEnginesAgree(**model, {});  // the empty scan is a valid query too
  }
}

// places_by_base lists every place once, by entry_base from the largest (ties: the smaller place):
// the sparse answer's bound on the places a query does not touch rests on that order.
TEST(InferenceTest, PlacesByBaseOrderEveryPlaceByItsBase) {
  testing::SyntheticSiteOptions site;
  site.buildings = 3;
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  auto model = SiteModel::Train(testing::MakeSyntheticSite(site), options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const SiteModel::Impl& impl = (*model)->impl();
  const std::vector<uint32_t>& order = impl.tables.places_by_base();
  const std::vector<double>& base = impl.tables.entry_base();
  ASSERT_EQ(order.size(), impl.places.num_places());
  std::vector<uint32_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  for (uint32_t p = 0; p < sorted.size(); ++p) ASSERT_EQ(sorted[p], p);
  for (size_t r = 1; r < order.size(); ++r) {
    const uint32_t a = order[r - 1], b = order[r];
    EXPECT_TRUE(base[a] > base[b] || (base[a] == base[b] && a < b)) << "rank " << r;
  }
}

TEST(InferenceTest, FastEqualsReferenceOnUjiIndoorLoc) {
  auto scans = LoadUjiCsvFile(FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz");
  ASSERT_TRUE(scans.ok()) << scans.status().ToString();
  std::vector<LabelledScan> building;  // one building keeps the reference engine quick
  for (const auto& s : *scans)
    if (s.location.building == 0) building.push_back(s);
  TrainOptions options;
  options.detector = DetectorParams{0.3135, 0.0004};
  auto model = SiteModel::Train(building, options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  for (size_t i = 0; i < building.size(); i += building.size() / 4) ExpectEnginesAgree(**model, building[i].readings);
}

// p(Z | L) as a product of the definition's probabilities, without logs or the inverted index.
TEST(InferenceTest, ObservationProbabilityMatchesDefinition) {
  ChowLiuTree tree;
  tree.parent = {-1, 0};
  tree.marginal = {0.3, 0.6};
  tree.given_parent_off = {0.3, 0.2};
  tree.given_parent_on = {0.3, 0.9};
  const DetectorParams d{0.7, 0.05};
  // Root, observed 1 at a place that observed 1: p(e=1|L) by Bayes with the marginal as prior.
  const double e_on = 0.7 * 0.3 / (0.7 * 0.3 + 0.05 * 0.7);
  EXPECT_NEAR(ObservationProbability(tree, d, 0, 1, 0, 1), 0.7 * e_on + 0.05 * (1 - e_on), 1e-15);
  // Child observed 0 with parent 1 at a place that observed 0.
  const double e1 = 0.3 * 0.6 / (0.3 * 0.6 + 0.95 * 0.4);
  auto term = [&](double detect_obs, double detect_other) {
    const double beta = 0.6 * detect_obs * (1 - 0.9), alpha = 0.4 * detect_other * 0.9;
    return beta / (alpha + beta);
  };
  const double expected = term(0.3, 0.7) * e1 + term(0.95, 0.05) * (1 - e1);
  EXPECT_NEAR(ObservationProbability(tree, d, 1, 0, 1, 0), expected, 1e-15);
  // The two values of an observation are a distribution.
  for (int u = 0; u < 2; ++u)
    for (int x = 0; x < 2; ++x)
      EXPECT_NEAR(ObservationProbability(tree, d, 1, 0, u, x) + ObservationProbability(tree, d, 1, 1, u, x), 1.0, 1e-12);
}

TEST(InferenceTest, MatchingPlaceWinsAndPosteriorSumsToOne) {
  auto scans = testing::MakeSyntheticSite({});
  TrainOptions options;
  options.detector = DetectorParams{0.9, 0.001};
  auto model = SiteModel::Train(scans, options);
  ASSERT_TRUE(model.ok());
  // The query must be one of the place scans: an environment scan is itself a sample of the
  // new-place hypothesis, which then rightly wins.
  const TrainingSplit split = SplitForTraining(scans, options.split);
  const LabelledScan& query = scans[split.places[5]];
  ASSERT_EQ(std::count(split.environment.begin(), split.environment.end(), split.places[5]), 0);
  LocalizeOptions lo;
  lo.top_k = static_cast<int>((*model)->info().places);
  auto result = (*model)->Localize(query.readings, lo);
  ASSERT_TRUE(result.ok());
  double sum = 0.0;
  for (const auto& m : result->matches) sum += m.probability;
  EXPECT_NEAR(sum, 1.0, 1e-9);
  EXPECT_EQ(result->location.building, query.location.building);
  EXPECT_EQ(result->location.floor, query.location.floor);
  EXPECT_LT(std::hypot(result->location.x - query.location.x, result->location.y - query.location.y), 15.0);
  EXPECT_GT(result->confidence, 0.5);
  EXPECT_LT(result->new_place_probability, 0.5);
}

TEST(InferenceTest, ScanFromNowhereHasHighNewPlaceProbability) {
  auto scans = testing::MakeSyntheticSite({});
  TrainOptions options;
  options.detector = DetectorParams{0.9, 0.001};
  auto model = SiteModel::Train(scans, options);
  ASSERT_TRUE(model.ok());
  auto known = (*model)->Localize(scans[0].readings, LocalizeOptions());
  auto unknown = (*model)->Localize({{"elsewhere-1", -40}, {"elsewhere-2", -60}}, LocalizeOptions());
  ASSERT_TRUE(known.ok() && unknown.ok());
  EXPECT_EQ(unknown->unknown_bssids, 2);
  EXPECT_EQ(unknown->known_readings, 0);
  EXPECT_GT(unknown->new_place_probability, known->new_place_probability);
}

TEST(InferenceTest, RejectsBadReadings) {
  auto scans = testing::MakeSyntheticSite({});
  TrainOptions options;
  options.detector = DetectorParams{0.9, 0.001};
  auto model = SiteModel::Train(scans, options);
  ASSERT_TRUE(model.ok());
  const std::string known = scans[0].readings[0].bssid;
  auto nan = (*model)->Localize({{known, std::nan("")}}, LocalizeOptions());
  EXPECT_EQ(nan.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(nan.status().message().find(known), std::string::npos);
  auto dup = (*model)->Localize({{known, -50}, {known, -60}}, LocalizeOptions());
  EXPECT_EQ(dup.status().code(), StatusCode::kInvalidArgument);
  LocalizeOptions negative;
  negative.top_k = -1;
  EXPECT_EQ((*model)->Localize({}, negative).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace fabloc
