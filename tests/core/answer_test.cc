// Tests of the posterior answer (core/answer.h) and the fingerprint distances it weighs
// (core/fingerprint_distance.h): the engine's distances against a brute-force Sorensen over powed
// RSSI, the sparse MakeFastAnswer against the plain MakeAnswer bit for bit on UJIIndoorLoc (jittered
// training scans and held-out users), WiFine and random sites, and hand-made cases of the building
// vote and of the FAB-MAP-only posterior.
// These reach into the model's inside (site_model_impl.h): the pieces under test live there.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/answer.h"
#include "core/csv_dataset.h"
#include "core/evaluation.h"
#include "core/fingerprint_distance.h"
#include "core/knn.h"
#include "core/site_model.h"
#include "core/site_model_impl.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

// Sorensen distance between the powed RSSI of two encoded scans, each level standing for the RSSI
// at the middle of its bin, computed over the union of their access points.
double BruteSorensen(const std::vector<ApLevel>& a, const std::vector<ApLevel>& b, const BinOptions& bins) {
  const KnnOptions knn;
  auto powed = [&](int level) {
    return PowedRssi(bins.lower_dbm + (level - 0.5) * bins.width_dbm, knn.min_rssi_dbm, knn.beta);
  };
  std::vector<double> va, vb;
  uint32_t aps = 0;
  for (const ApLevel& l : a) aps = std::max(aps, l.ap + 1);
  for (const ApLevel& l : b) aps = std::max(aps, l.ap + 1);
  va.assign(aps, 0.0);
  vb.assign(aps, 0.0);
  for (const ApLevel& l : a) va[l.ap] = powed(l.level);
  for (const ApLevel& l : b) vb[l.ap] = powed(l.level);
  double diff = 0.0, sum = 0.0;
  for (uint32_t i = 0; i < aps; ++i) diff += std::abs(va[i] - vb[i]), sum += va[i] + vb[i];
  return sum > 0.0 ? diff / sum : 1.0;
}

std::vector<ApLevel> PlaceLevels(const PlaceDatabase& places, uint32_t p) {
  return std::vector<ApLevel>(places.levels_begin(p), places.levels_end(p));
}

// Each RSSI moved by a seeded -4..+4 dB, so a query is like a training scan but not a copy of one.
std::vector<Reading> Jitter(std::vector<Reading> readings, std::mt19937_64* rng) {
  std::uniform_int_distribution<int> shift(-4, 4);
  for (Reading& r : readings) r.rssi_dbm += shift(*rng);
  return readings;
}

void ExpectSameResult(const LocalizeResult& a, const LocalizeResult& b) {
  EXPECT_EQ(a.location.building, b.location.building);
  EXPECT_EQ(a.location.floor, b.location.floor);
  EXPECT_EQ(a.location.x, b.location.x);
  EXPECT_EQ(a.location.y, b.location.y);
  EXPECT_EQ(a.confidence, b.confidence);
  EXPECT_EQ(a.new_place_probability, b.new_place_probability);
  EXPECT_EQ(a.accuracy_m, b.accuracy_m);
  ASSERT_EQ(a.matches.size(), b.matches.size());
  for (size_t m = 0; m < a.matches.size(); ++m) {
    EXPECT_EQ(a.matches[m].place_id, b.matches[m].place_id);
    EXPECT_EQ(a.matches[m].probability, b.matches[m].probability);
  }
}

// The sparse engine (FastSparseLikelihoods) against the dense one's likelihoods `ll` and matches, bit
// for bit, every place's likelihood included, and MakeSparseAnswer against MakeFastAnswer and
// MakeAnswer for each of `options` it applies to.
void ExpectSparseAnswersEqualFast(const SiteModel::Impl& impl, const EncodedScan& query, const std::vector<double>& ll,
                                  const FingerprintMatches& matches, const std::vector<double>& distances,
                                  const std::vector<AnswerOptions>& options) {
  const PlaceDatabase& places = impl.places;
  SparseLikelihoods sparse;
  FastSparseLikelihoods(impl, query, &sparse);
  ASSERT_EQ(sparse.matched.places, matches.places);
  ASSERT_EQ(sparse.matched.distances, matches.distances);
  ASSERT_EQ(sparse.matched_ll.size(), matches.places.size());
  for (size_t i = 0; i < matches.places.size(); ++i) ASSERT_EQ(sparse.matched_ll[i], ll[matches.places[i]]);
  for (size_t i = 0; i < sparse.others.size(); ++i) {
    ASSERT_EQ(sparse.others_ll[i], ll[sparse.others[i]]);
    if (i > 0) {
      ASSERT_LT(sparse.others[i - 1], sparse.others[i]);
    }
  }
  for (uint32_t p = 0; p < places.num_places(); ++p) ASSERT_EQ(sparse.ll(p), ll[p]) << "place " << p;
  for (const AnswerOptions& o : options) {
    if (!SparseAnswerApplies(AnswerMode::kPosterior, o, 0)) continue;
    const LocalizeResult fast = MakeFastAnswer(places, ll, &matches, AnswerMode::kPosterior, o, 0);
    ExpectSameResult(MakeSparseAnswer(places, sparse, o), fast);
    ExpectSameResult(MakeAnswer(places, ll, distances, AnswerMode::kPosterior, o, 0), fast);
    // The fitted new-place probability and the calibrated radius are keyed by the nearest place's
    // distance, the smallest of the matches' (1 without any).
    const double nearest = matches.Nearest();
    const double logit = o.new_place_offset + o.new_place_slope * nearest + std::log(o.new_place_prior) -
                         std::log1p(-o.new_place_prior);
    EXPECT_DOUBLE_EQ(fast.new_place_probability, 1.0 / (1.0 + std::exp(-logit)));
    if (o.nearest_accuracy.calibrated()) {
      EXPECT_EQ(fast.accuracy_m, o.nearest_accuracy.Radius(nearest));
    }
  }
}

// MakeFastAnswer over the sparse matches the engine sums with the likelihoods against MakeAnswer
// over brute-force dense distances, on the same log-likelihoods, for every query (with the site's
// own answer settings and with the defaults); and the public Localize of both engines within
// rounding of each other (every `reference_every`th query: the reference engine is slow by design).
void ExpectFastAnswersEqualReference(const SiteModel& model, const std::vector<std::vector<Reading>>& queries,
                                     size_t reference_every = 10) {
  const SiteModel::Impl& impl = model.impl();
  const PlaceDatabase& places = impl.places;
  const BinOptions& bins = impl.encoder.bins();
  std::vector<double> ll, ll_alone, distances;
  FingerprintMatches matches, alone;
  for (size_t q = 0; q < queries.size(); ++q) {
    const std::vector<Reading>& readings = queries[q];
    auto query = impl.encoder.Encode(readings);
    ASSERT_TRUE(query.ok()) << query.status().ToString();
    FastLogLikelihoods(impl, *query, &ll, &matches);
    // Summed in the likelihood pass, the matches are those of PlaceFingerprints::Matches bit for bit,
    // and the likelihoods those of the engine without them.
    FastLogLikelihoods(impl, *query, &ll_alone);
    ASSERT_EQ(ll, ll_alone);
    impl.fingerprints.Matches(places, *query, &alone);
    ASSERT_EQ(matches.places, alone.places);
    ASSERT_EQ(matches.distances, alone.distances);
    impl.fingerprints.Distances(places, *query, &distances);
    for (uint32_t p = 0; p < places.num_places(); p += 7) {
      ASSERT_NEAR(distances[p], BruteSorensen(query->levels, PlaceLevels(places, p), bins), 1e-12);
    }
    AnswerOptions defaults = impl.answer;
    defaults.fingerprint_weight = 20.0;
    defaults.position_temperature = 0.05;
    // Half the kNN position and the fitted new-place probability, which the site may not have fitted.
    AnswerOptions blended = defaults;
    blended.position_knn_blend = 0.5;
    blended.new_place_offset = -3.0;
    blended.new_place_slope = 8.0;
    // The settings tuning chose for the server's default site (a warm floor temperature, a light
    // fingerprint weight): thousands of places carry weight, many of them sharing no access point
    // with the query, so the sparse answer gathers the building's unlisted places beside the listed.
    AnswerOptions served = blended;
    served.temperature = 0.02;
    served.fingerprint_weight = 10.0;
    // A radius by the nearest place's distance, whose top bin grows with it.
    served.nearest_accuracy.key_edges = {0.2, 0.4, 0.6};
    served.nearest_accuracy.radius_m = {2.5, 4.0, 7.0, 12.0};
    served.nearest_accuracy.top_scale_key = 0.7;
    for (const AnswerOptions& options : {impl.answer, defaults, blended, served}) {
      const LocalizeResult plain = MakeAnswer(places, ll, distances, AnswerMode::kPosterior, options, 3);
      const LocalizeResult fast = MakeFastAnswer(places, ll, &matches, AnswerMode::kPosterior, options, 3);
      ExpectSameResult(plain, fast);
    }
    ExpectSparseAnswersEqualFast(impl, *query, ll, matches, distances, {impl.answer, blended, served});

    if (q % reference_every != 0) continue;  // the reference engine is slow by design
    LocalizeOptions fast_engine, reference_engine;
    reference_engine.engine = EngineKind::kReference;
    auto a = model.Localize(readings, fast_engine);
    auto b = model.Localize(readings, reference_engine);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->location.building, b->location.building);
    EXPECT_EQ(a->location.floor, b->location.floor);
    EXPECT_NEAR(a->location.x, b->location.x, 1e-6);
    EXPECT_NEAR(a->location.y, b->location.y, 1e-6);
    EXPECT_NEAR(a->confidence, b->confidence, 1e-9);
  }
}

// The same, on a model trained on `training` with the paper's detector.
void ExpectFastAnswersEqualReferenceOnModelOf(const std::vector<LabelledScan>& training,
                                              const std::vector<std::vector<Reading>>& queries,
                                              size_t reference_every = 10) {
  TrainOptions options;
  options.detector = DetectorParams{0.3135, 0.0004};
  auto model = SiteModel::Train(training, options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  ExpectFastAnswersEqualReference(**model, queries, reference_every);
}

TEST(FingerprintDistanceTest, EqualsBruteForceSorensenOverPowedRssi) {
  auto scans = testing::MakeSyntheticSite({});
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  auto model = SiteModel::Train(scans, options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const SiteModel::Impl& impl = (*model)->impl();
  std::mt19937_64 rng(3);
  std::vector<double> distances;
  FingerprintMatches matches;
  for (size_t i = 0; i < scans.size(); i += 5) {
    auto query = impl.encoder.Encode(Jitter(scans[i].readings, &rng));
    ASSERT_TRUE(query.ok());
    impl.fingerprints.Distances(impl.places, *query, &distances);
    impl.fingerprints.Matches(impl.places, *query, &matches);
    ASSERT_EQ(distances.size(), impl.places.num_places());
    std::vector<bool> listed(distances.size(), false);
    for (size_t m = 0; m < matches.places.size(); ++m) {
      if (m > 0) {
        ASSERT_LT(matches.places[m - 1], matches.places[m]);
      }
      listed[matches.places[m]] = true;
      EXPECT_EQ(matches.distances[m], distances[matches.places[m]]);
    }
    for (uint32_t p = 0; p < distances.size(); ++p) {
      EXPECT_NEAR(distances[p], BruteSorensen(query->levels, PlaceLevels(impl.places, p), impl.encoder.bins()), 1e-12)
          << "place " << p;
      if (!listed[p]) {
        EXPECT_EQ(distances[p], 1.0) << "unlisted place " << p;
      }
    }
  }
}

TEST(AnswerTest, FastAnswerEqualsPlainAnswerOnUjiIndoorLoc) {
  auto all = LoadUjiCsvFile(FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz");
  ASSERT_TRUE(all.ok()) << all.status().ToString();
  // Every 8th scan trains (all three buildings); scans in between are the queries.
  std::vector<LabelledScan> training;
  std::vector<std::vector<Reading>> queries;
  std::mt19937_64 rng(11);
  for (size_t i = 0; i < all->size(); ++i) {
    if (i % 8 == 0) training.push_back((*all)[i]);
    if (i % 97 == 5) queries.push_back(Jitter((*all)[i].readings, &rng));
  }
  queries.push_back({});                             // hears nothing: every place at distance 1
  queries.push_back({(*all)[0].readings.front()});  // one access point only
  ExpectFastAnswersEqualReferenceOnModelOf(training, queries);
}

// Queries from users the model never saw (UJIIndoorLoc's users are its phones' holders): a site
// tuned on held-out users answers new users, whose scans match its places less well than a jittered
// training scan does, so the unvisited places count more often.
TEST(AnswerTest, FastAnswerEqualsPlainAnswerForHeldOutUsers) {
  auto all = LoadUjiCsvFile(FABLOC_SOURCE_DIR "/data/ujiindoorloc-training.csv.gz");
  ASSERT_TRUE(all.ok()) << all.status().ToString();
  const HeldOutSplit split = SplitByUserOrPhone(*all, 0.2, 7);
  ASSERT_FALSE(split.held_out.empty());
  std::vector<LabelledScan> training;
  for (size_t k = 0; k < split.train.size(); k += 3) training.push_back((*all)[split.train[k]]);
  std::vector<std::vector<Reading>> queries;
  for (size_t k = 0; k < split.held_out.size(); k += 23) queries.push_back((*all)[split.held_out[k]].readings);
  ExpectFastAnswersEqualReferenceOnModelOf(training, queries, 25);
}

// WiFine's walked trajectories, a second site with other phones and buildings: trained on its
// training trajectories, asked with its validation ones. Skipped where the data set is not installed.
TEST(AnswerTest, FastAnswerEqualsPlainAnswerOnWiFine) {
  // The project's datasets sit beside the repository, in ../shared/datasets.
  const std::string dir = FABLOC_SOURCE_DIR "/../shared/datasets/wifine/";
  if (!std::ifstream(dir + "train.csv.gz").good()) GTEST_SKIP() << "WiFine is not installed at " << dir;
  auto train = LoadUjiCsvFile(dir + "train.csv.gz");
  auto validation = LoadUjiCsvFile(dir + "validation.csv.gz");
  ASSERT_TRUE(train.ok()) << train.status().ToString();
  ASSERT_TRUE(validation.ok()) << validation.status().ToString();
  std::vector<LabelledScan> training;
  for (size_t i = 0; i < train->size(); i += 2) training.push_back((*train)[i]);
  std::vector<std::vector<Reading>> queries;
  for (size_t i = 0; i < validation->size(); i += 17) queries.push_back((*validation)[i].readings);
  ExpectFastAnswersEqualReferenceOnModelOf(training, queries, 40);
}

TEST(AnswerTest, FastAnswerEqualsPlainAnswerOnRandomSites) {
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    testing::SyntheticSiteOptions site;
    site.seed = seed;
    site.buildings = 1 + static_cast<int>(seed % 3);
    site.floors = 1 + static_cast<int>(seed % 2) * 2;
    site.aps_per_floor = 3 + static_cast<int>(seed);
    auto scans = testing::MakeSyntheticSite(site);
    TrainOptions options;
    options.detector = DetectorParams{0.61, 0.003};
    options.split.seed = seed;
    auto model = SiteModel::Train(scans, options);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    std::mt19937_64 rng(seed);
    std::vector<std::vector<Reading>> queries;
    for (size_t i = 0; i < scans.size(); i += 3) queries.push_back(Jitter(scans[i].readings, &rng));
    // Weak, partial scans: the few access points heard make the unvisited places count.
    for (size_t i = 1; i < scans.size(); i += 9) {
      queries.push_back(std::vector<Reading>(scans[i].readings.begin(),
                                             scans[i].readings.begin() + std::min<size_t>(1, scans[i].readings.size())));
    }
    SCOPED_TRACE("seed " + std::to_string(seed));
    ExpectFastAnswersEqualReference(**model, queries);
  }
}

// Random small sites where only some places are visited (distance below 1), sometimes fewer than the
// vote or a floor's position needs, so that both the sparse path and its fall-backs answer.
TEST(AnswerTest, FastAnswerEqualsPlainAnswerWhenFewPlacesAreVisited) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 400; ++trial) {
    const uint32_t n = 20 + static_cast<uint32_t>(rng() % 60);
    std::vector<EncodedScan> scans(n);
    std::vector<Location> locations;
    std::vector<double> ll(n), distances(n, 1.0);
    FingerprintMatches matches;
    const bool few = trial % 4 == 0;  // fewer visited places than the vote takes
    const double visit = few ? 0.1 : unit(rng);  // share of places visited
    for (uint32_t p = 0; p < n; ++p) {
      scans[p].levels.push_back(ApLevel{0, 3});
      locations.push_back(Location{static_cast<int32_t>(p * 3 / n), static_cast<int32_t>(rng() % 3),
                                   100.0 * unit(rng), 100.0 * unit(rng)});
      ll[p] = -50.0 - 400.0 * unit(rng);
      if (unit(rng) < visit) {
        distances[p] = unit(rng) * unit(rng);
        matches.places.push_back(p);
        matches.distances.push_back(distances[p]);
      }
    }
    const PlaceDatabase places = PlaceDatabase::Build(scans, locations, {}, 1);
    AnswerOptions options;
    options.temperature = trial % 3 == 0 ? 0.005 : 0.2 * unit(rng) + 1e-3;
    options.position_temperature = 0.5 * unit(rng) + 1e-3;
    options.fingerprint_weight = trial % 5 == 0 ? 4.0 : 20.0;
    options.position_places = 1 + static_cast<int>(rng() % (few ? 2 : 10));
    if (trial % 2 == 1) {
      options.position_knn_blend = trial % 6 == 1 ? 1.0 : unit(rng);
      options.new_place_offset = -5.0 * unit(rng);
      options.new_place_slope = 10.0 * unit(rng);
    }
    SCOPED_TRACE("trial " + std::to_string(trial));
    ExpectSameResult(MakeAnswer(places, ll, distances, AnswerMode::kPosterior, options, 2),
                     MakeFastAnswer(places, ll, &matches, AnswerMode::kPosterior, options, 2));
  }
}

// A hand-made site: building 0 holds many places of middling fingerprint distance, building 1 a
// few very near ones. Levels are only there to give each place an access point.
struct HandMadeSite {
  PlaceDatabase places;
  std::vector<double> ll;
  std::vector<double> distances;

  // Every place is visited (all are nearer than distance 1).
  FingerprintMatches Matches() const {
    FingerprintMatches matches;
    for (uint32_t p = 0; p < places.num_places(); ++p) {
      matches.places.push_back(p);
      matches.distances.push_back(distances[p]);
    }
    return matches;
  }
};

AnswerOptions HandMadeOptions(double fingerprint_weight) {
  AnswerOptions options;
  options.temperature = 1.0;
  options.position_temperature = 1.0;
  options.fingerprint_weight = fingerprint_weight;
  return options;
}

HandMadeSite MakeHandMadeSite() {
  HandMadeSite site;
  std::vector<EncodedScan> scans;
  std::vector<Location> locations;
  for (int i = 0; i < 30; ++i) {
    EncodedScan s;
    s.levels.push_back(ApLevel{0, 5});
    scans.push_back(s);
    locations.push_back(Location{0, i % 2, 1.0 * i, 0.0});
    site.ll.push_back(-100.0);  // FAB-MAP favours building 0
    site.distances.push_back(0.5);
  }
  for (int i = 0; i < 3; ++i) {
    EncodedScan s;
    s.levels.push_back(ApLevel{1, 5});
    scans.push_back(s);
    locations.push_back(Location{1, 2, 100.0 + i, 50.0});
    site.ll.push_back(-110.0);
    site.distances.push_back(0.05);
  }
  site.places = PlaceDatabase::Build(scans, locations, {}, 2);
  return site;
}

TEST(AnswerTest, BuildingVoteFollowsTheNearestFingerprints) {
  const HandMadeSite site = MakeHandMadeSite();
  const AnswerOptions options = HandMadeOptions(20.0);
  // The 11 nearest: building 1's three (1/0.05 each) outvote eight of building 0 (1/0.5 each),
  // although building 0 holds almost all FAB-MAP mass.
  const LocalizeResult answer = MakeAnswer(site.places, site.ll, site.distances, AnswerMode::kPosterior, options, 0);
  EXPECT_EQ(answer.location.building, 1);
  EXPECT_EQ(answer.location.floor, 2);
  EXPECT_NEAR(answer.location.x, 101.0, 1e-9);
  EXPECT_NEAR(answer.confidence, 3 / 0.05 / (3 / 0.05 + 8 / 0.5), 1e-4);
  const FingerprintMatches matches = site.Matches();
  ExpectSameResult(MakeFastAnswer(site.places, site.ll, &matches, AnswerMode::kPosterior, options, 0), answer);
}

TEST(AnswerTest, ZeroFingerprintWeightIsTheFabMapOnlyPosterior) {
  const HandMadeSite site = MakeHandMadeSite();
  const AnswerOptions options = HandMadeOptions(0.0);
  const LocalizeResult with = MakeAnswer(site.places, site.ll, site.distances, AnswerMode::kPosterior, options, 2);
  const LocalizeResult without = MakeAnswer(site.places, site.ll, {}, AnswerMode::kPosterior, options, 2);
  ExpectSameResult(with, without);
  const FingerprintMatches matches = site.Matches();
  ExpectSameResult(MakeFastAnswer(site.places, site.ll, &matches, AnswerMode::kPosterior, options, 2), without);
  // FAB-MAP alone: building 0 (30 places at e^-100 against 3 at e^-110), its floors split 15/15 and
  // the tie goes to floor 0, whose places are x = 0, 2, .., 28 with equal weight.
  EXPECT_EQ(without.location.building, 0);
  EXPECT_EQ(without.location.floor, 0);
  EXPECT_NEAR(without.confidence, 0.5, 1e-3);
  // The 8 heaviest of floor 0 tie; the smaller place ids win: x = 0, 2, .., 14.
  EXPECT_NEAR(without.location.x, 7.0, 1e-9);
}

// The kNN share moves the position toward the voters of the answered floor (1 / distance weights),
// never the building or floor.
TEST(AnswerTest, KnnShareMovesThePositionToTheAnsweredFloorsVoters) {
  HandMadeSite site = MakeHandMadeSite();
  // Building 1's three places (x = 100, 101, 102; y = 50) at distances 0.05, 0.1, 0.2: they still
  // outvote building 0 (20 + 10 + 5 against 8 x 2), and their kNN mean x (about 3520 / 35) differs from
  // the answer's, which weighs them e^-1, e^-2, e^-4.
  site.distances[30] = 0.05, site.distances[31] = 0.1, site.distances[32] = 0.2;
  const FingerprintMatches matches = site.Matches();
  AnswerOptions options = HandMadeOptions(20.0);
  const LocalizeResult alone = MakeAnswer(site.places, site.ll, site.distances, AnswerMode::kPosterior, options, 0);
  ASSERT_EQ(alone.location.building, 1);
  const double e1 = std::exp(-1.0), e2 = std::exp(-2.0), e4 = std::exp(-4.0);
  EXPECT_NEAR(alone.location.x, (100.0 * e1 + 101.0 * e2 + 102.0 * e4) / (e1 + e2 + e4), 1e-9);
  const double w0 = 1.0 / (0.05 + 1e-6), w1 = 1.0 / (0.1 + 1e-6), w2 = 1.0 / (0.2 + 1e-6);  // the vote's weights
  const double knn_x = (w0 * 100.0 + w1 * 101.0 + w2 * 102.0) / (w0 + w1 + w2);
  for (double share : {0.25, 1.0}) {
    options.position_knn_blend = share;
    const LocalizeResult blended =
        MakeAnswer(site.places, site.ll, site.distances, AnswerMode::kPosterior, options, 0);
    EXPECT_EQ(blended.location.building, alone.location.building);
    EXPECT_EQ(blended.location.floor, alone.location.floor);
    EXPECT_NEAR(blended.location.x, (1.0 - share) * alone.location.x + share * knn_x, 1e-6);
    EXPECT_NEAR(blended.location.y, (1.0 - share) * alone.location.y + share * 50.0, 1e-9);
    ExpectSameResult(MakeFastAnswer(site.places, site.ll, &matches, AnswerMode::kPosterior, options, 0), blended);
  }
}

// With a fitted slope the new-place probability is the logistic of the nearest fingerprint
// distance, with the prior's log-odds added.
TEST(AnswerTest, FittedNewPlaceProbabilityFollowsTheNearestFingerprintDistance) {
  const HandMadeSite site = MakeHandMadeSite();
  AnswerOptions options = HandMadeOptions(20.0);
  options.new_place_prior = 0.1;
  options.new_place_offset = -4.0;
  options.new_place_slope = 10.0;
  const LocalizeResult answer = MakeAnswer(site.places, site.ll, site.distances, AnswerMode::kPosterior, options, 0);
  const double logit = -4.0 + 10.0 * 0.05 + std::log(0.1 / 0.9);  // nearest place at distance 0.05
  EXPECT_NEAR(answer.new_place_probability, 1.0 / (1.0 + std::exp(-logit)), 1e-12);
  // Farther from every place, more likely new.
  HandMadeSite far = site;
  for (double& d : far.distances) d = std::min(1.0, d + 0.4);
  EXPECT_GT(MakeAnswer(far.places, far.ll, far.distances, AnswerMode::kPosterior, options, 0).new_place_probability,
            answer.new_place_probability);
  // Without fingerprint evidence (and so for top-1) FAB-MAP's own hypothesis answers.
  const LocalizeResult fabmap = MakeAnswer(site.places, site.ll, {}, AnswerMode::kPosterior, options, 0);
  options.new_place_slope = 0.0;
  EXPECT_EQ(fabmap.new_place_probability,
            MakeAnswer(site.places, site.ll, {}, AnswerMode::kPosterior, options, 0).new_place_probability);
}

// A site of several campuses, each building hearing only its own access points: the sparse engine
// touches the places the query's access points (and their tree children's) reach, not the site's,
// and its answers equal the dense engine's bit for bit, through the public Localize too. The
// thread's scratch serves every model, so queries alternate between this site and a small one.
TEST(AnswerTest, SparseAnswerEqualsDenseOnASiteOfSeveralCampuses) {
  testing::SyntheticSiteOptions campus;
  campus.buildings = 6;
  campus.floors = 3;
  campus.aps_per_floor = 5;
  campus.locations_per_floor = 10;
  campus.scans_per_location = 3;
  campus.seed = 9;
  const std::vector<LabelledScan> scans = testing::MakeSyntheticSite(campus);
  const std::vector<LabelledScan> small_scans = testing::MakeSyntheticSite({});
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  auto trained = SiteModel::Train(scans, options);
  auto small = SiteModel::Train(small_scans, options);
  ASSERT_TRUE(trained.ok() && small.ok());
  // The fitted new-place probability, which the default answer has once a site is tuned.
  auto impl = std::make_shared<SiteModel::Impl>((*trained)->impl());
  impl->answer.new_place_offset = -3.0;
  impl->answer.new_place_slope = 8.0;
  const SiteModel model(impl);
  ASSERT_TRUE(SparseAnswerApplies(AnswerMode::kPosterior, impl->answer, 0));
  AnswerOptions small_options = (*small)->impl().answer;
  small_options.new_place_offset = -3.0;
  small_options.new_place_slope = 8.0;

  std::mt19937_64 rng(9);
  std::vector<double> ll, distances;
  FingerprintMatches matches;
  SparseLikelihoods sparse;
  size_t touched = 0, queries = 0;
  for (size_t i = 0; i < scans.size(); i += 4) {
    std::vector<Reading> readings = Jitter(scans[i].readings, &rng);
    if (i % 12 == 8) readings.resize(std::min<size_t>(readings.size(), 2));  // a weak scan
    auto query = impl->encoder.Encode(readings);
    ASSERT_TRUE(query.ok());
    FastLogLikelihoods(*impl, *query, &ll, &matches);
    impl->fingerprints.Distances(impl->places, *query, &distances);
    SCOPED_TRACE("scan " + std::to_string(i));
    ExpectSparseAnswersEqualFast(*impl, *query, ll, matches, distances, {impl->answer});
    FastSparseLikelihoods(*impl, *query, &sparse);
    touched += sparse.matched.places.size() + sparse.others.size();
    ++queries;

    auto served = model.Localize(readings, LocalizeOptions{});
    ASSERT_TRUE(served.ok());
    ExpectSameResult(*served, MakeFastAnswer(impl->places, ll, &matches, AnswerMode::kPosterior, impl->answer, 0));

    const LabelledScan& other = small_scans[i % small_scans.size()];
    auto small_query = (*small)->impl().encoder.Encode(Jitter(other.readings, &rng));
    ASSERT_TRUE(small_query.ok());
    FastLogLikelihoods((*small)->impl(), *small_query, &ll, &matches);
    (*small)->impl().fingerprints.Distances((*small)->impl().places, *small_query, &distances);
    ExpectSparseAnswersEqualFast((*small)->impl(), *small_query, ll, matches, distances, {small_options});
  }
  // Each campus holds a sixth of the places: a query touches well under half of the site's.
  EXPECT_LT(touched, queries * impl->places.num_places() / 2);
}

}  // namespace
}  // namespace fabloc
