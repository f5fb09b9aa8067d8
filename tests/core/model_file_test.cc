// Tests of the binary model file (docs/model-format.md): a save/load round trip answers exactly as
// the trained model does, and truncated, bit-flipped, wrongly labelled or structurally corrupt files
// are refused with DATA_LOSS naming the file.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "core/site_model.h"
#include "core/site_model_impl.h"
#include "core/track_filter.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

using ::testing::HasSubstr;

constexpr size_t kHeaderBytes = 24;  // magic 8, version 4, reserved 4, payload length 8
constexpr size_t kTrailerBytes = 4;  // CRC-32
// Version 4's tracking parameters near the end of the payload: two flags and ten f64.
constexpr size_t kTrackSectionBytes = 2 + 10 * sizeof(double);
// Version 5's kNN position share, new-place offset and slope at the end of the payload.
constexpr size_t kVersionFiveBytes = 3 * sizeof(double);
// Version 6's tracked answer's single-scan share, heading weight and place headings after them.
size_t VersionSixBytes(const SiteModel& model) {
  return 2 * sizeof(double) + sizeof(uint64_t) + model.impl().place_headings.size() * sizeof(float);
}
// Version 7's raw kNN share and the kNN scans' four arrays.
// A model whose raw kNN share is 0 stores no scans.
// The bytes version 8 added at the end: the kNN floor vote's weight and the kNN offset range.
constexpr size_t kVersionEightBytes = 2 * sizeof(double);
// The tracked answers' accuracy radii, the last field of version 9.
size_t TrackedRadiiBytes(const SiteModel& model) {
  const AccuracyCalibration& c = model.impl().track.accuracy;
  return 4 + 8 * (c.key_edges.size() + c.radius_m.size()) + 1;  // and whether they are factors
}
// The bytes version 9 added at the end: the accuracy radii by the nearest fingerprint distance and
// the tracked answers' radii.
size_t VersionNineBytes(const SiteModel& model) {
  const AccuracyCalibration& c = model.impl().answer.nearest_accuracy;
  return 4 + 8 * (c.key_edges.size() + c.radius_m.size()) + sizeof(double) + TrackedRadiiBytes(model);
}
// The bytes version 10 added at the end: the tracking smoother's answer error per accuracy radius.
constexpr size_t kVersionTenBytes = sizeof(double);
// The bytes version 11 added at the end: the walked-network matching's share and gate, and the network.
size_t VersionElevenBytes(const SiteModel& model) {
  const WalkedNetwork& network = model.impl().walked_network;
  return 2 * sizeof(double) + 2 * sizeof(uint64_t) + network.points().size() * sizeof(Location) +
         network.starts().size() * sizeof(uint32_t);
}
size_t VersionSevenBytes(const SiteModel& model) {
  const KnnScans none;
  const KnnScans& knn = UsesRawKnn(model.impl().answer) ? model.impl().knn_scans : none;
  return sizeof(double) + 4 * sizeof(uint64_t) + knn.offsets.size() * sizeof(uint32_t) +
         knn.aps.size() * sizeof(uint32_t) + knn.rssi_dbm.size() * sizeof(float) + knn.size() * sizeof(Location);
}
// Where version 2 put the fingerprint weight (an f64) in the options block; version 1 lacks it.
constexpr size_t kFingerprintWeightOffset = kHeaderBytes + 8 + 8 + 4 + 8 + 8 + 8 + 4 + 8;
// Where version 3 put the new-place exclusion radius and the accuracy radii: after the position
// temperature.
constexpr size_t kExclusionOffset = kFingerprintWeightOffset + 2 * 8;
// The answer's temperature: after the bins (lower edge, width, count) and the detector.
constexpr size_t kTemperatureOffset = kHeaderBytes + 8 + 8 + 4 + 8 + 8;

std::shared_ptr<const SiteModel> TrainSmallSite(double width_dbm = 5.0) {
  testing::SyntheticSiteOptions site;
  site.locations_per_floor = 6;
  auto scans = testing::MakeSyntheticSite(site);
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  options.bins.width_dbm = width_dbm;
  options.trained_at_unix_ms = 1'700'000'000'000;
  options.split.seed = 42;
  auto model = SiteModel::Train(scans, options);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  return model.ok() ? *model : nullptr;
}

// Every answer field a client sees, for both engines and both answer modes, over many queries.
void ExpectSameAnswers(const SiteModel& a, const SiteModel& b) {
  auto scans = testing::MakeSyntheticSite({});
  for (EngineKind engine : {EngineKind::kFast, EngineKind::kReference}) {
    for (AnswerMode mode : {AnswerMode::kTop1, AnswerMode::kPosterior}) {
      for (size_t i = 0; i < scans.size(); i += 3) {
        LocalizeOptions options;
        options.engine = engine;
        options.answer = mode;
        options.top_k = 5;
        auto ra = a.Localize(scans[i].readings, options);
        auto rb = b.Localize(scans[i].readings, options);
        ASSERT_TRUE(ra.ok() && rb.ok());
        EXPECT_EQ(ra->location.building, rb->location.building);
        EXPECT_EQ(ra->location.floor, rb->location.floor);
        EXPECT_EQ(ra->location.x, rb->location.x);
        EXPECT_EQ(ra->location.y, rb->location.y);
        EXPECT_EQ(ra->confidence, rb->confidence);
        EXPECT_EQ(ra->new_place_probability, rb->new_place_probability);
        EXPECT_EQ(ra->accuracy_m, rb->accuracy_m);
        ASSERT_EQ(ra->matches.size(), rb->matches.size());
        for (size_t m = 0; m < ra->matches.size(); ++m) {
          EXPECT_EQ(ra->matches[m].place_id, rb->matches[m].place_id);
          EXPECT_EQ(ra->matches[m].log_likelihood, rb->matches[m].log_likelihood);
          EXPECT_EQ(ra->matches[m].probability, rb->matches[m].probability);
        }
      }
    }
  }
}

// Fixes the payload length and checksum after an edit, so that only the structural checks remain.
void Reseal(std::string* bytes) {
  const uint64_t payload = bytes->size() - kHeaderBytes - kTrailerBytes;
  std::memcpy(bytes->data() + 16, &payload, sizeof(payload));
  const uint32_t crc = static_cast<uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(bytes->data()), static_cast<uInt>(bytes->size() - kTrailerBytes)));
  std::memcpy(bytes->data() + bytes->size() - kTrailerBytes, &crc, sizeof(crc));
}

// Byte offset of the tree's parent array (its element count, then the elements): after the header,
// the fixed options block and the vocabulary strings.
size_t ParentArrayOffset(const SiteModel& model) {
  const AnswerOptions& answer = model.impl().answer;
  auto calibration_bytes = [](const AccuracyCalibration& c) {
    return 4 + 8 * (c.key_edges.size() + c.radius_m.size());
  };
  // + position_temperature, the exclusion radius and the accuracy radii (version 3)
  size_t offset = kFingerprintWeightOffset + 8 + 8 + 8 + calibration_bytes(answer.accuracy) +
                  calibration_bytes(answer.top1_accuracy) + 1 + 8 + 8 + 4;
  offset += 4;  // vocabulary count
  for (const std::string& b : model.encoder().vocabulary().bssids()) offset += 4 + b.size();
  return offset + 4;  // Chow-Liu sample count
}

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() / ("fabloc_model_file_test." + std::to_string(::getpid()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

void WriteRaw(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

TEST(ModelFileTest, SaveLoadLocalizeGivesIdenticalAnswers) {
  for (double width : {5.0, 10.0}) {
    auto model = TrainSmallSite(width);
    ASSERT_NE(model, nullptr);
    TempDir dir;
    const std::string path = dir.File("site.fabloc");
    ASSERT_TRUE(SaveModelFile(*model, path).ok());
    auto loaded = LoadModelFile(path);
    ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
    ExpectSameAnswers(*model, **loaded);
    EXPECT_EQ((*loaded)->Serialize(), model->Serialize());
  }
}

// A model fresh from training takes the memory it takes once saved and loaded: training's arrays
// are released at their exact sizes, not with what appending to them left over. The same with the
// kNN scans a site keeps for its kNN share (built as a fold model builds them, with their share).
TEST(ModelFileTest, ALoadedModelTakesTheMemoryOfTheTrainedOne) {
  for (double width : {5.0, 10.0}) {
    auto trained = TrainSmallSite(width);
    ASSERT_NE(trained, nullptr);
    auto loaded = SiteModel::Deserialize(trained->Serialize(), "mem");
    ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
    EXPECT_EQ((*loaded)->MemoryBytes(), trained->MemoryBytes()) << width;
  }
  auto built = BuildModelImpl(testing::MakeSyntheticSite({.locations_per_floor = 6}), TrainOptions(),
                              DetectorParams{0.61, 0.003});
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  ASSERT_GT((*built)->knn_scans.size(), 0u);
  (*built)->answer.raw_knn_share = 0.5;
  const SiteModel with_knn(*built);
  auto loaded = SiteModel::Deserialize(with_knn.Serialize(), "knn.fabloc");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  ASSERT_EQ((*loaded)->impl().knn_scans.aps, with_knn.impl().knn_scans.aps);
  EXPECT_EQ((*loaded)->MemoryBytes(), with_knn.MemoryBytes());
}

TEST(ModelFileTest, RoundTripKeepsModelInfo) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  auto loaded = SiteModel::Deserialize(model->Serialize(), "mem");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  const ModelInfo& a = model->info();
  const ModelInfo& b = (*loaded)->info();
  EXPECT_EQ(a.places, b.places);
  EXPECT_EQ(a.access_points, b.access_points);
  EXPECT_EQ(a.features, b.features);
  EXPECT_EQ(a.tree_edges, b.tree_edges);
  EXPECT_EQ(a.training_scans, b.training_scans);
  EXPECT_EQ(a.bins.lower_dbm, b.bins.lower_dbm);
  EXPECT_EQ(a.bins.width_dbm, b.bins.width_dbm);
  EXPECT_EQ(a.bins.count, b.bins.count);
  EXPECT_EQ(a.detector.pzge, b.detector.pzge);
  EXPECT_EQ(a.detector.pzgne, b.detector.pzgne);
  EXPECT_EQ(a.tuned, b.tuned);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.trained_at_unix_ms, b.trained_at_unix_ms);
  EXPECT_EQ(model->encoder().vocabulary().bssids(), (*loaded)->encoder().vocabulary().bssids());
}

TEST(ModelFileTest, TruncatedFileIsDataLossNamingTheFileAtEveryCut) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  const std::string bytes = model->Serialize();
  std::vector<size_t> cuts = {0, 1, 7, 8, 12, 23, 24, 25, bytes.size() - 5, bytes.size() - 4, bytes.size() - 1};
  for (size_t cut = 31; cut < bytes.size(); cut += 97) cuts.push_back(cut);
  for (size_t cut : cuts) {
    SCOPED_TRACE("cut at " + std::to_string(cut) + " of " + std::to_string(bytes.size()));
    auto loaded = SiteModel::Deserialize(std::string_view(bytes).substr(0, cut), "cut.fabloc");
    ASSERT_FALSE(loaded.ok());
    EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss);
    EXPECT_THAT(loaded.status().message(), HasSubstr("cut.fabloc"));
  }
  TempDir dir;
  const std::string path = dir.File("truncated.fabloc");
  WriteRaw(path, bytes.substr(0, bytes.size() / 2));
  auto loaded = LoadModelFile(path);
  EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(loaded.status().message(), HasSubstr(path));
  EXPECT_THAT(loaded.status().message(), HasSubstr("truncated"));
}

TEST(ModelFileTest, EveryFlippedBitIsRejected) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  const std::string bytes = model->Serialize();
  size_t tried = 0;
  for (size_t pos = 0; pos < bytes.size(); pos += (pos < 64 ? 1 : 13)) {
    for (int bit : {0, 5, 7}) {
      std::string flipped = bytes;
      flipped[pos] = static_cast<char>(flipped[pos] ^ (1 << bit));
      auto loaded = SiteModel::Deserialize(flipped, "flipped.fabloc");
      ASSERT_FALSE(loaded.ok()) << "bit " << bit << " of byte " << pos << " accepted";
      EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss);
      EXPECT_THAT(loaded.status().message(), HasSubstr("flipped.fabloc"));
      ++tried;
    }
  }
  EXPECT_GT(tried, 300u);
}

TEST(ModelFileTest, PayloadFlipIsAChecksumMismatch) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  std::string bytes = model->Serialize();
  bytes[bytes.size() / 2] ^= 0x10;
  auto loaded = SiteModel::Deserialize(bytes, "crc.fabloc");
  EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(loaded.status().message(), HasSubstr("checksum"));
}

TEST(ModelFileTest, WrongMagicIsRejected) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  std::string bytes = model->Serialize();
  bytes.replace(0, 8, "NOTMODEL");
  auto loaded = SiteModel::Deserialize(bytes, "magic.fabloc");
  EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(loaded.status().message(), HasSubstr("magic.fabloc"));
  EXPECT_THAT(loaded.status().message(), HasSubstr("not a fabloc model file"));
  // A CSV handed over as a model is the likely mistake.
  auto csv = SiteModel::Deserialize("WAP001,WAP002,LONGITUDE,LATITUDE,FLOOR,BUILDINGID\n", "data.csv");
  EXPECT_EQ(csv.status().code(), StatusCode::kDataLoss);
}

TEST(ModelFileTest, UnknownVersionIsRejectedNamingIt) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  for (uint32_t version : {0u, 12u, 0xFFFFFFFFu}) {
    std::string bytes = model->Serialize();
    std::memcpy(bytes.data() + 8, &version, sizeof(version));
    Reseal(&bytes);  // a well-formed file of another version, not a corrupted one
    auto loaded = SiteModel::Deserialize(bytes, "version.fabloc");
    EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss);
    EXPECT_THAT(loaded.status().message(), HasSubstr("version.fabloc"));
    EXPECT_THAT(loaded.status().message(), HasSubstr("version " + std::to_string(version)));
  }
}

// The bytes version 3 added: the exclusion radius and the accuracy radii in the options block, and
// the sample locations after the place locations. Removing them gives the version 2 layout.
// `bytes` without the `section` bytes that end its payload, marked as `version` (resealed): the
// layout of the version before that section was added.
std::string WithoutLastSection(std::string bytes, size_t section, uint32_t version) {
  bytes.erase(bytes.size() - kTrailerBytes - section, section);
  std::memcpy(bytes.data() + 8, &version, sizeof(version));
  Reseal(&bytes);
  return bytes;
}

// The model's file as version 10 wrote it: without the walked network and its matching.
std::string AsVersionTen(const SiteModel& model) {
  return WithoutLastSection(model.Serialize(), VersionElevenBytes(model), 10);
}

// The model's file as version 9 wrote it: without the smoother's answer error per radius either.
std::string AsVersionNine(const SiteModel& model) {
  return WithoutLastSection(AsVersionTen(model), kVersionTenBytes, 9);
}

// The model's file as version 8 wrote it: without the accuracy radii by the nearest distance.
std::string AsVersionEight(const SiteModel& model) {
  return WithoutLastSection(AsVersionNine(model), VersionNineBytes(model), 8);
}

// The model's file as version 7 wrote it: without the kNN floor vote's weight and offset range either.
std::string AsVersionSeven(const SiteModel& model) {
  return WithoutLastSection(AsVersionEight(model), kVersionEightBytes, 7);
}

// The model's file as version 6 wrote it: without the raw kNN share and the kNN scans either.
std::string AsVersionSix(const SiteModel& model) {
  return WithoutLastSection(AsVersionSeven(model), VersionSevenBytes(model), 6);
}

// The model's file as version 5 wrote it: without the tracked single-scan share and headings either.
std::string AsVersionFive(const SiteModel& model) {
  return WithoutLastSection(AsVersionSix(model), VersionSixBytes(model), 5);
}

// The model's file as version 4 wrote it: without the kNN share and new-place fit either.
std::string AsVersionFour(const SiteModel& model) {
  return WithoutLastSection(AsVersionFive(model), kVersionFiveBytes, 4);
}

// The model's file as version 3 wrote it: without the tracking parameters either.
std::string AsVersionThree(const SiteModel& model) {
  return WithoutLastSection(AsVersionFour(model), kTrackSectionBytes, 3);
}

std::string AsVersionTwo(const SiteModel& model) {
  std::string bytes = AsVersionThree(model);
  const SiteModel::Impl& impl = model.impl();
  auto calibration_bytes = [](const AccuracyCalibration& c) {
    return 4 + 8 * (c.key_edges.size() + c.radius_m.size());
  };
  const size_t samples = impl.places.size() - impl.places.num_places();
  EXPECT_EQ(impl.places.sample_locations().size(), samples);
  const size_t sample_bytes = 8 + samples * sizeof(Location);
  bytes.erase(bytes.size() - kTrailerBytes - sample_bytes, sample_bytes);
  bytes.erase(kExclusionOffset, 8 + calibration_bytes(impl.answer.accuracy) +
                                    calibration_bytes(impl.answer.top1_accuracy));
  const uint32_t version = 2;
  std::memcpy(bytes.data() + 8, &version, sizeof(version));
  Reseal(&bytes);
  return bytes;
}

// Version 2 files (before the accuracy radii) still load, without accuracy radii (accuracy_m 0)
// and with every sample in the new-place hypothesis, answering top-1 exactly as before.
TEST(ModelFileTest, VersionTwoFileLoadsWithoutAccuracyRadii) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  ASSERT_FALSE(model->impl().answer.accuracy.radius_m.empty()) << "training calibrates the radii";
  auto loaded = SiteModel::Deserialize(AsVersionTwo(*model), "v2.fabloc");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_TRUE((*loaded)->impl().answer.accuracy.radius_m.empty());
  EXPECT_TRUE((*loaded)->impl().places.sample_locations().empty());
  EXPECT_EQ((*loaded)->impl().answer.new_place_exclusion_m, 0.0);
  LocalizeOptions posterior;
  auto scans = testing::MakeSyntheticSite({});
  for (size_t i = 0; i < scans.size(); i += 5) {
    auto a = model->Localize(scans[i].readings, posterior);
    auto b = (*loaded)->Localize(scans[i].readings, posterior);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->location.x, b->location.x);
    EXPECT_GT(a->accuracy_m, 0.0);
    EXPECT_EQ(b->accuracy_m, 0.0);
  }
  uint32_t version = 0;
  const std::string rewritten = (*loaded)->Serialize();
  std::memcpy(&version, rewritten.data() + 8, sizeof(version));
  EXPECT_EQ(version, 11u);
}

// The model's file with its kNN position share, new-place offset and slope rewritten (resealed).
std::string WithVersionFiveFields(const SiteModel& model, double share, double offset, double slope) {
  std::string bytes = model.Serialize();
  const size_t at = bytes.size() - kTrailerBytes - VersionElevenBytes(model) - kVersionTenBytes - VersionNineBytes(model) - kVersionEightBytes - VersionSevenBytes(model) - VersionSixBytes(model) - kVersionFiveBytes;
  const double fields[3] = {share, offset, slope};
  std::memcpy(bytes.data() + at, fields, sizeof(fields));
  Reseal(&bytes);
  return bytes;
}

// Version 4 files (before the kNN position share and the new-place fit) load with share 0 and
// slope 0: the places' mean and FAB-MAP's own new-place hypothesis, as they answered; the fields
// round-trip through a version 7 file.
TEST(ModelFileTest, VersionFourFileLoadsAnsweringAsBefore) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  auto fitted = SiteModel::Deserialize(WithVersionFiveFields(*model, 0.5, -6.0, 12.0), "v5.fabloc");
  ASSERT_TRUE(fitted.ok()) << fitted.status().ToString();
  EXPECT_EQ((*fitted)->impl().answer.position_knn_blend, 0.5);
  EXPECT_EQ((*fitted)->impl().answer.new_place_offset, -6.0);
  EXPECT_EQ((*fitted)->impl().answer.new_place_slope, 12.0);
  EXPECT_EQ((*fitted)->Serialize(), WithVersionFiveFields(*model, 0.5, -6.0, 12.0)) << "the fields round-trip";
  auto loaded = SiteModel::Deserialize(AsVersionFour(**fitted), "v4.fabloc");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ((*loaded)->impl().answer.position_knn_blend, 0.0);
  EXPECT_EQ((*loaded)->impl().answer.new_place_slope, 0.0);
  auto unfitted = SiteModel::Deserialize(WithVersionFiveFields(*model, 0.0, 0.0, 0.0), "unfitted.fabloc");
  ASSERT_TRUE(unfitted.ok()) << unfitted.status().ToString();
  LocalizeOptions posterior;
  auto scans = testing::MakeSyntheticSite({});
  size_t new_place_differs = 0, position_differs = 0;
  for (size_t i = 0; i < scans.size(); i += 7) {
    auto a = (*unfitted)->Localize(scans[i].readings, posterior);
    auto b = (*loaded)->Localize(scans[i].readings, posterior);
    auto c = (*fitted)->Localize(scans[i].readings, posterior);
    ASSERT_TRUE(a.ok() && b.ok() && c.ok());
    EXPECT_EQ(a->new_place_probability, b->new_place_probability);
    EXPECT_EQ(a->location.x, b->location.x);
    EXPECT_EQ(b->location.floor, c->location.floor) << "the share moves the position, never the floor";
    new_place_differs += b->new_place_probability != c->new_place_probability ? 1 : 0;
    position_differs += b->location.x != c->location.x ? 1 : 0;
  }
  EXPECT_GT(new_place_differs, 0u);
  EXPECT_GT(position_differs, 0u);
}

// A kNN share outside [0, 1], a NaN or infinite offset or slope, or a negative slope, behind a
// valid checksum is refused.
TEST(ModelFileTest, VersionFiveFieldsOutOfRangeAreRejected) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const std::vector<std::array<double, 3>> bad{{-0.1, 0.0, 1.0}, {1.5, 0.0, 1.0}, {nan, 0.0, 1.0}, {0.5, nan, 1.0},
                                               {0.5, inf, 1.0},  {0.5, 0.0, -1.0}, {0.5, 0.0, nan}, {0.5, 0.0, inf}};
  for (const auto& [share, offset, slope] : bad) {
    auto loaded = SiteModel::Deserialize(WithVersionFiveFields(*model, share, offset, slope), "fit.fabloc");
    EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss) << share << " " << offset << " " << slope;
    EXPECT_THAT(loaded.status().message(), HasSubstr("fit.fabloc"));
    EXPECT_THAT(loaded.status().message(), HasSubstr("out of"));
  }
}

// The model's file with its tracked single-scan share rewritten (resealed).
std::string WithSingleScanShare(const SiteModel& model, double share) {
  std::string bytes = model.Serialize();
  std::memcpy(bytes.data() + bytes.size() - kTrailerBytes - VersionElevenBytes(model) - kVersionTenBytes - VersionNineBytes(model) - kVersionEightBytes - VersionSevenBytes(model) - VersionSixBytes(model), &share,
              sizeof(share));
  Reseal(&bytes);
  return bytes;
}

// Version 5 files (before the tracked answer's single-scan share) load with share 0 and answer a
// track as a share-0 file does; the share round-trips through a version 6 file, and one outside
// [0, 1] is refused.
TEST(ModelFileTest, VersionFiveFileLoadsWithNoSingleScanShare) {
  auto trained = TrainSmallSite();
  ASSERT_NE(trained, nullptr);
  // Without the walked-network matching (version 11), which a version 5 file cannot hold either.
  auto unmatched = std::make_shared<SiteModel::Impl>(trained->impl());
  unmatched->track.network_share = 0.0;
  auto model = std::make_shared<const SiteModel>(unmatched);
  auto shared = SiteModel::Deserialize(WithSingleScanShare(*model, 0.4), "v6.fabloc");
  ASSERT_TRUE(shared.ok()) << shared.status().ToString();
  EXPECT_EQ((*shared)->impl().track.single_share, 0.4);
  EXPECT_EQ((*shared)->Serialize(), WithSingleScanShare(*model, 0.4)) << "the share round-trips";
  auto five = SiteModel::Deserialize(AsVersionFive(**shared), "v5.fabloc");
  ASSERT_TRUE(five.ok()) << five.status().ToString();
  EXPECT_EQ((*five)->impl().track.single_share, 0.0);
  auto unshared = SiteModel::Deserialize(WithSingleScanShare(*model, 0.0), "v6.fabloc");
  ASSERT_TRUE(unshared.ok()) << unshared.status().ToString();
  LocalizeOptions posterior;
  auto scans = testing::MakeSyntheticSite({});
  TrackState a_state, b_state;
  for (size_t i = 0; i < scans.size() && i < 60; i += 3) {
    auto a = LocalizeTracked(**five, scans[i].readings, posterior, a_state, 5.0, static_cast<int64_t>(i) * 5000);
    auto b = LocalizeTracked(**unshared, scans[i].readings, posterior, b_state, 5.0, static_cast<int64_t>(i) * 5000);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->result.location.x, b->result.location.x);
    EXPECT_EQ(a->result.location.y, b->result.location.y);
    a_state = a->state;
    b_state = b->state;
  }
  for (double share : {-0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    auto loaded = SiteModel::Deserialize(WithSingleScanShare(*model, share), "share.fabloc");
    EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss) << share;
    EXPECT_THAT(loaded.status().message(), HasSubstr("share.fabloc"));
    EXPECT_THAT(loaded.status().message(), HasSubstr("out of"));
  }
}

// A model trained on walks stores its places' headings; a file whose headings are not one per
// place, or out of [-pi, pi], behind a valid checksum, is refused.
TEST(ModelFileTest, PlaceHeadingsRoundTripAndBadOnesAreRefused) {
  testing::SyntheticSiteOptions site;
  site.locations_per_floor = 6;
  std::vector<LabelledScan> walk = testing::MakeSyntheticSite(site);
  for (size_t i = 0; i < walk.size(); ++i) {
    walk[i].user_id = 1;
    walk[i].phone_id = 1;
    walk[i].timestamp = static_cast<int64_t>(i);
  }
  TrainOptions options;
  options.detector = DetectorParams{0.61, 0.003};
  auto model = SiteModel::Train(walk, options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const std::vector<float>& headings = (*model)->impl().place_headings;
  ASSERT_EQ(headings.size(), (*model)->info().places);
  auto loaded = SiteModel::Deserialize((*model)->Serialize(), "walked.fabloc");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ((*loaded)->Serialize(), (*model)->Serialize());
  // The last heading is the array's last element, just before version 7's and 8's fields.
  std::string bytes = (*model)->Serialize();
  const size_t headings_end = bytes.size() - kTrailerBytes - VersionElevenBytes(**model) - kVersionTenBytes - VersionNineBytes(**model) - kVersionEightBytes - VersionSevenBytes(**model);
  const float out_of_range = 4.0f;
  std::memcpy(bytes.data() + headings_end - sizeof(float), &out_of_range, sizeof(float));
  Reseal(&bytes);
  auto bad = SiteModel::Deserialize(bytes, "heading.fabloc");
  EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(bad.status().message(), HasSubstr("heading.fabloc"));
  EXPECT_THAT(bad.status().message(), HasSubstr("heading out of"));
  // One heading too few: the count says so.
  bytes = (*model)->Serialize();
  const size_t count_at = headings_end - headings.size() * sizeof(float) - sizeof(uint64_t);
  const uint64_t fewer = headings.size() - 1;
  std::memcpy(bytes.data() + count_at, &fewer, sizeof(fewer));
  bytes.erase(headings_end - sizeof(float), sizeof(float));
  Reseal(&bytes);
  auto short_file = SiteModel::Deserialize(bytes, "count.fabloc");
  EXPECT_EQ(short_file.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(short_file.status().message(), HasSubstr("place headings for"));
}

// Version 3 files (before the tracking filter) load with the filter off and answer single scans
// exactly as before (their radii by the spread: version 9's by the nearest distance are left out).
TEST(ModelFileTest, VersionThreeFileLoadsWithTrackingOff) {
  auto trained = TrainSmallSite();
  ASSERT_NE(trained, nullptr);
  auto by_spread = std::make_shared<SiteModel::Impl>(trained->impl());
  by_spread->answer.nearest_accuracy = AccuracyCalibration();
  auto model = std::make_shared<const SiteModel>(by_spread);
  auto loaded = SiteModel::Deserialize(AsVersionThree(*model), "v3.fabloc");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_FALSE((*loaded)->impl().track.enabled);
  LocalizeOptions posterior;
  auto scans = testing::MakeSyntheticSite({});
  for (size_t i = 0; i < scans.size(); i += 7) {
    auto a = model->Localize(scans[i].readings, posterior);
    auto b = (*loaded)->Localize(scans[i].readings, posterior);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->location.x, b->location.x);
    EXPECT_EQ(a->accuracy_m, b->accuracy_m);
  }
}

// The model's file with its raw kNN share rewritten (resealed).
std::string WithRawKnnShare(const SiteModel& model, double raw) {
  std::string bytes = model.Serialize();
  std::memcpy(bytes.data() + bytes.size() - kTrailerBytes - VersionElevenBytes(model) - kVersionTenBytes - VersionNineBytes(model) - kVersionEightBytes - VersionSevenBytes(model), &raw, sizeof(raw));
  Reseal(&bytes);
  return bytes;
}

// Version 6 files (before the raw kNN share and the kNN scans) load without a kNN database,
// answering as a file with share 0; the share and scans round-trip through a version 7 file, and a
// share outside [0, 1] or malformed scans are refused.
TEST(ModelFileTest, VersionSixFileLoadsWithoutTheKnnPosition) {
  auto trained = TrainSmallSite();
  ASSERT_NE(trained, nullptr);
  EXPECT_EQ(trained->impl().knn, nullptr) << "a site with share 0 keeps no kNN database";
  // The kNN database a fold model of the same scans builds (tuning.cc), as a fitted site keeps it.
  auto built = BuildModelImpl(testing::MakeSyntheticSite({.locations_per_floor = 6}), TrainOptions(),
                              DetectorParams{0.61, 0.003});
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  ASSERT_GT((*built)->knn_scans.size(), 0u);
  auto unshared = SiteModel::Deserialize(trained->Serialize(), "share0.fabloc");
  ASSERT_TRUE(unshared.ok()) << unshared.status().ToString();
  EXPECT_EQ((*unshared)->impl().knn, nullptr) << "a site with share 0 stores no kNN scans";
  // A site whose answer uses the kNN position stores its scans.
  auto with_share = std::make_shared<SiteModel::Impl>(trained->impl());
  with_share->knn_scans = (*built)->knn_scans;
  with_share->knn = (*built)->knn;
  with_share->answer.raw_knn_share = 0.5;
  auto model = std::make_shared<const SiteModel>(with_share);
  auto fitted = SiteModel::Deserialize(WithRawKnnShare(*model, 0.5), "v7.fabloc");
  ASSERT_TRUE(fitted.ok()) << fitted.status().ToString();
  EXPECT_EQ((*fitted)->impl().answer.raw_knn_share, 0.5);
  ASSERT_NE((*fitted)->impl().knn, nullptr);
  EXPECT_EQ((*fitted)->impl().knn_scans.aps, model->impl().knn_scans.aps);
  EXPECT_EQ((*fitted)->Serialize(), WithRawKnnShare(*model, 0.5)) << "the fields round-trip";
  auto six = SiteModel::Deserialize(AsVersionSix(**fitted), "v6.fabloc");
  ASSERT_TRUE(six.ok()) << six.status().ToString();
  EXPECT_EQ((*six)->impl().answer.raw_knn_share, 0.0);
  EXPECT_EQ((*six)->impl().knn, nullptr);
  auto unfitted = SiteModel::Deserialize(WithRawKnnShare(*model, 0.0), "v7.fabloc");
  ASSERT_TRUE(unfitted.ok()) << unfitted.status().ToString();
  LocalizeOptions posterior;
  auto scans = testing::MakeSyntheticSite({});
  size_t position_differs = 0;
  for (size_t i = 0; i < scans.size(); i += 7) {
    auto a = (*unfitted)->Localize(scans[i].readings, posterior);
    auto b = (*six)->Localize(scans[i].readings, posterior);
    auto c = (*fitted)->Localize(scans[i].readings, posterior);
    ASSERT_TRUE(a.ok() && b.ok() && c.ok());
    EXPECT_EQ(a->location.x, b->location.x);
    EXPECT_EQ(a->location.y, b->location.y);
    EXPECT_EQ(b->location.floor, c->location.floor) << "the share moves the position, never the floor";
    position_differs += b->location.x != c->location.x ? 1 : 0;
  }
  EXPECT_GT(position_differs, 0u);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (double raw : {-0.1, 1.5, nan}) {
    auto loaded = SiteModel::Deserialize(WithRawKnnShare(*model, raw), "shares.fabloc");
    EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss) << raw;
    EXPECT_THAT(loaded.status().message(), HasSubstr("shares.fabloc"));
    EXPECT_THAT(loaded.status().message(), HasSubstr("out of [0, 1]"));
  }
  // A reading's access point beyond the vocabulary, behind a valid checksum.
  std::string bytes = model->Serialize();
  const KnnScans& knn = model->impl().knn_scans;
  const size_t aps_at = bytes.size() - kTrailerBytes - VersionElevenBytes(*model) - kVersionTenBytes - VersionNineBytes(*model) - kVersionEightBytes - VersionSevenBytes(*model) + sizeof(double) +
                        sizeof(uint64_t) + knn.offsets.size() * sizeof(uint32_t) + sizeof(uint64_t);
  const uint32_t beyond = static_cast<uint32_t>(model->encoder().vocabulary().size());
  std::memcpy(bytes.data() + aps_at, &beyond, sizeof(beyond));
  Reseal(&bytes);
  auto loaded = SiteModel::Deserialize(bytes, "scans.fabloc");
  EXPECT_EQ(loaded.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(loaded.status().message(), HasSubstr("scans.fabloc"));
  EXPECT_THAT(loaded.status().message(), HasSubstr("kNN scans: reading 0"));
}

// The model's file with its kNN floor vote weight and offset range rewritten (resealed).
std::string WithKnnFloorWeight(const SiteModel& model, double weight, double range_db) {
  std::string bytes = model.Serialize();
  const double fields[2] = {weight, range_db};
  std::memcpy(bytes.data() + bytes.size() - kTrailerBytes - VersionElevenBytes(model) - kVersionTenBytes - VersionNineBytes(model) - kVersionEightBytes, fields, sizeof(fields));
  Reseal(&bytes);
  return bytes;
}

// Version 7 files (before the kNN floor vote and offset search) load with weight 0 and range 0; a site whose answer uses only the
// floor vote (raw share 0) still stores its kNN scans; the weight round-trips through a version 8
// file, and one outside [0, 1] is refused.
TEST(ModelFileTest, VersionSevenFileLoadsWithoutTheKnnFloorVote) {
  auto trained = TrainSmallSite();
  ASSERT_NE(trained, nullptr);
  auto built = BuildModelImpl(testing::MakeSyntheticSite({.locations_per_floor = 6}), TrainOptions(),
                              DetectorParams{0.61, 0.003});
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  auto voting = std::make_shared<SiteModel::Impl>(trained->impl());
  voting->knn_scans = (*built)->knn_scans;
  voting->knn = (*built)->knn;
  voting->answer.raw_knn_share = 0.0;
  voting->answer.knn_floor_weight = 0.5;
  voting->answer.knn_offset_range_db = 5.0;
  auto model = std::make_shared<const SiteModel>(voting);
  auto loaded = SiteModel::Deserialize(model->Serialize(), "v8.fabloc");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ((*loaded)->impl().answer.knn_floor_weight, 0.5);
  EXPECT_EQ((*loaded)->impl().answer.knn_offset_range_db, 5.0);
  ASSERT_NE((*loaded)->impl().knn, nullptr) << "the floor vote alone keeps the kNN scans";
  EXPECT_EQ((*loaded)->Serialize(), model->Serialize());
  auto seven = SiteModel::Deserialize(AsVersionSeven(*model), "v7.fabloc");
  ASSERT_TRUE(seven.ok()) << seven.status().ToString();
  EXPECT_EQ((*seven)->impl().answer.knn_floor_weight, 0.0);
  EXPECT_EQ((*seven)->impl().answer.knn_offset_range_db, 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (double weight : {-0.25, 1.25, nan}) {
    auto bad = SiteModel::Deserialize(WithKnnFloorWeight(*model, weight, 5.0), "vote.fabloc");
    EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss) << weight;
    EXPECT_THAT(bad.status().message(), HasSubstr("vote.fabloc"));
    EXPECT_THAT(bad.status().message(), HasSubstr("floor vote weight out of [0, 1]"));
  }
  for (double range : {-1.0, 41.0, nan}) {
    auto bad = SiteModel::Deserialize(WithKnnFloorWeight(*model, 0.5, range), "range.fabloc");
    EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss) << range;
    EXPECT_THAT(bad.status().message(), HasSubstr("kNN offset range out of [0, 40] dB"));
  }
}

// The model's file with the f64 `back` f64s before the end of its payload rewritten (resealed): 1
// is the nearest-distance radii's top scale key, 2 their last radius.
std::string WithNearestRadiiField(const SiteModel& model, size_t back, double value) {
  std::string bytes = model.Serialize();
  std::memcpy(bytes.data() + bytes.size() - kTrailerBytes - VersionElevenBytes(model) - kVersionTenBytes - TrackedRadiiBytes(model) - back * sizeof(double), &value,
              sizeof(value));
  Reseal(&bytes);
  return bytes;
}

// Version 8 files (before the accuracy radii by the nearest fingerprint distance) load without them
// and give the spread's radius, as they answered, at the same positions; the radii round-trip
// through a version 9 file, and a radius that is negative or not finite is refused.
TEST(ModelFileTest, VersionEightFileLoadsWithTheSpreadRadii) {
  auto trained = TrainSmallSite();
  ASSERT_NE(trained, nullptr);
  ASSERT_TRUE(trained->impl().answer.nearest_accuracy.calibrated()) << "training calibrates them";
  // Radii unlike the spread's, so that which one answers shows.
  auto custom = std::make_shared<SiteModel::Impl>(trained->impl());
  custom->answer.nearest_accuracy.key_edges = {0.5};
  custom->answer.nearest_accuracy.radius_m = {3.25, 11.5};
  custom->answer.nearest_accuracy.top_scale_key = 0.75;
  auto model = std::make_shared<const SiteModel>(custom);
  auto nine = SiteModel::Deserialize(model->Serialize(), "v9.fabloc");
  ASSERT_TRUE(nine.ok()) << nine.status().ToString();
  EXPECT_EQ((*nine)->impl().answer.nearest_accuracy.key_edges, custom->answer.nearest_accuracy.key_edges);
  EXPECT_EQ((*nine)->impl().answer.nearest_accuracy.radius_m, custom->answer.nearest_accuracy.radius_m);
  EXPECT_EQ((*nine)->impl().answer.nearest_accuracy.top_scale_key, 0.75);
  auto eight = SiteModel::Deserialize(AsVersionEight(*model), "v8.fabloc");
  ASSERT_TRUE(eight.ok()) << eight.status().ToString();
  EXPECT_FALSE((*eight)->impl().answer.nearest_accuracy.calibrated());
  auto by_spread = std::make_shared<SiteModel::Impl>(trained->impl());
  by_spread->answer.nearest_accuracy = AccuracyCalibration();
  const SiteModel spread_only(by_spread);
  auto scans = testing::MakeSyntheticSite({});
  for (size_t i = 0; i < scans.size(); i += 3) {
    auto a = (*nine)->Localize(scans[i].readings, LocalizeOptions());
    auto b = (*eight)->Localize(scans[i].readings, LocalizeOptions());
    auto c = spread_only.Localize(scans[i].readings, LocalizeOptions());
    ASSERT_TRUE(a.ok() && b.ok() && c.ok());
    EXPECT_EQ(a->location.x, b->location.x);
    EXPECT_EQ(a->location.y, b->location.y);
    EXPECT_TRUE(a->accuracy_m == 3.25 || a->accuracy_m >= 11.5) << a->accuracy_m;
    EXPECT_GT(b->accuracy_m, 0.0);
    EXPECT_EQ(b->accuracy_m, c->accuracy_m);
  }
  for (size_t back : {1u, 2u}) {
    for (double value : {-1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
      auto bad = SiteModel::Deserialize(WithNearestRadiiField(*model, back, value), "radius.fabloc");
      EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss) << back << " " << value;
      EXPECT_THAT(bad.status().message(), HasSubstr("radius.fabloc"));
      EXPECT_THAT(bad.status().message(), HasSubstr("nearest-distance accuracy radii out of range"));
    }
  }
}

// The tracked answers' own radii (the last field of version 9) round-trip; a version 9 file written
// before they were added (ending after the nearest-distance radii) loads without them, and its
// tracked answers take the spread radii, as they did; a radius that is negative or not finite, or
// edges out of order, are refused.
TEST(ModelFileTest, TrackedRadiiRoundTripAndAFileWithoutThemLoads) {
  auto trained = TrainSmallSite();
  ASSERT_NE(trained, nullptr);
  auto custom = std::make_shared<SiteModel::Impl>(trained->impl());
  custom->track.accuracy.key_edges = {2.0, 5.0};
  custom->track.accuracy.radius_m = {1.5, 4.25, 9.0};
  custom->track.accuracy_relative = true;
  const SiteModel model(custom);
  auto nine = SiteModel::Deserialize(model.Serialize(), "v9.fabloc");
  ASSERT_TRUE(nine.ok()) << nine.status().ToString();
  EXPECT_EQ((*nine)->impl().track.accuracy.key_edges, custom->track.accuracy.key_edges);
  EXPECT_EQ((*nine)->impl().track.accuracy.radius_m, custom->track.accuracy.radius_m);
  EXPECT_TRUE((*nine)->impl().track.accuracy_relative);
  EXPECT_EQ((*nine)->Serialize(), model.Serialize());

  std::string before_field = AsVersionNine(model);
  before_field.erase(before_field.size() - kTrailerBytes - TrackedRadiiBytes(model), TrackedRadiiBytes(model));
  Reseal(&before_field);
  auto early = SiteModel::Deserialize(before_field, "early-v9.fabloc");
  ASSERT_TRUE(early.ok()) << early.status().ToString();
  EXPECT_FALSE((*early)->impl().track.accuracy.calibrated());
  EXPECT_EQ((*early)->impl().answer.nearest_accuracy.radius_m, custom->answer.nearest_accuracy.radius_m);

  const size_t radii_end = model.Serialize().size() - kTrailerBytes - VersionElevenBytes(model) - kVersionTenBytes - 1;
  for (size_t back : {1u, 3u, 4u}) {  // the last radius, the first radius, the second edge
    for (double value : {-1.0, std::numeric_limits<double>::quiet_NaN(), 1.0}) {
      if (value == 1.0 && back != 4u) continue;  // 1.0 is a fine radius; as the second edge it is out of order
      std::string bytes = model.Serialize();
      std::memcpy(bytes.data() + radii_end - back * sizeof(double), &value, sizeof(value));
      Reseal(&bytes);
      auto bad = SiteModel::Deserialize(bytes, "tracked.fabloc");
      EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss) << back << " " << value;
      EXPECT_THAT(bad.status().message(), HasSubstr("tracked.fabloc"));
      EXPECT_THAT(bad.status().message(), HasSubstr("tracked accuracy radii out of range"));
    }
  }
  std::string kind = model.Serialize();
  kind[radii_end] = 2;
  Reseal(&kind);
  auto bad_kind = SiteModel::Deserialize(kind, "kind.fabloc");
  EXPECT_EQ(bad_kind.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(bad_kind.status().message(), HasSubstr("tracked radius kind"));
}

// The smoother's answer error per accuracy radius (version 10) round-trips; a version 9 file loads
// with 0 (one error for every scan), as it answered; a value negative or not finite is refused.
TEST(ModelFileTest, NoisePerRadiusRoundTripsAndAVersionNineFileLoadsWithout) {
  auto trained = TrainSmallSite();
  ASSERT_NE(trained, nullptr);
  auto custom = std::make_shared<SiteModel::Impl>(trained->impl());
  custom->track.noise_per_radius = 3.0;
  const SiteModel model(custom);
  auto ten = SiteModel::Deserialize(model.Serialize(), "v10.fabloc");
  ASSERT_TRUE(ten.ok()) << ten.status().ToString();
  EXPECT_EQ((*ten)->impl().track.noise_per_radius, 3.0);
  EXPECT_EQ((*ten)->Serialize(), model.Serialize());
  auto nine = SiteModel::Deserialize(AsVersionNine(model), "v9.fabloc");
  ASSERT_TRUE(nine.ok()) << nine.status().ToString();
  EXPECT_EQ((*nine)->impl().track.noise_per_radius, 0.0);
  EXPECT_EQ((*nine)->impl().track.accuracy.radius_m, custom->track.accuracy.radius_m);
  for (double value : {-1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    std::string bytes = model.Serialize();
    std::memcpy(bytes.data() + bytes.size() - kTrailerBytes - VersionElevenBytes(model) - kVersionTenBytes, &value, sizeof(value));
    Reseal(&bytes);
    auto bad = SiteModel::Deserialize(bytes, "noise.fabloc");
    EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss) << value;
    EXPECT_THAT(bad.status().message(), HasSubstr("noise.fabloc"));
    EXPECT_THAT(bad.status().message(), HasSubstr("error per radius out of range"));
  }
  // A version 9 file ends after the tracked radii: one more byte is not a version 10 field.
  std::string truncated = AsVersionTen(model);
  truncated.erase(truncated.size() - kTrailerBytes - 1, 1);
  Reseal(&truncated);
  EXPECT_EQ(SiteModel::Deserialize(truncated, "short.fabloc").status().code(), StatusCode::kDataLoss);
}

// The walked network and its matching (version 11) round-trip; a version 10 file loads with the
// matching off and no network; a share out of range or a polyline that is not one is refused.
TEST(ModelFileTest, WalkedNetworkRoundTripsAndAVersionTenFileLoadsWithout) {
  auto trained = TrainSmallSite();
  ASSERT_NE(trained, nullptr);
  auto custom = std::make_shared<SiteModel::Impl>(trained->impl());
  custom->track.network_share = 0.5;
  custom->track.network_gate_m = 8.0;
  auto network = WalkedNetwork::FromPolylines({Location{0, 0, 0.0, 0.0}, Location{0, 0, 10.0, 0.0},
                                               Location{0, 1, 0.0, 5.0}, Location{0, 1, 0.0, 9.0}},
                                              {0, 2});
  ASSERT_TRUE(network.ok()) << network.status().ToString();
  custom->walked_network = std::move(network).value();
  const SiteModel model(custom);
  auto eleven = SiteModel::Deserialize(model.Serialize(), "v11.fabloc");
  ASSERT_TRUE(eleven.ok()) << eleven.status().ToString();
  EXPECT_EQ((*eleven)->impl().track.network_share, 0.5);
  EXPECT_EQ((*eleven)->impl().track.network_gate_m, 8.0);
  EXPECT_EQ((*eleven)->impl().walked_network.starts(), custom->walked_network.starts());
  EXPECT_EQ((*eleven)->Serialize(), model.Serialize());
  Location on;
  ASSERT_TRUE((*eleven)->impl().walked_network.Nearest(Location{0, 0, 4.0, 1.5}, 2.0, &on));
  EXPECT_EQ(on.x, 4.0);
  EXPECT_EQ(on.y, 0.0);
  auto ten = SiteModel::Deserialize(AsVersionTen(model), "v10.fabloc");
  ASSERT_TRUE(ten.ok()) << ten.status().ToString();
  EXPECT_EQ((*ten)->impl().track.network_share, 0.0);
  EXPECT_TRUE((*ten)->impl().walked_network.empty());
  EXPECT_EQ((*ten)->impl().track.noise_per_radius, custom->track.noise_per_radius);
  const size_t share_at = model.Serialize().size() - kTrailerBytes - VersionElevenBytes(model);
  for (double value : {-0.5, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    std::string bytes = model.Serialize();
    std::memcpy(bytes.data() + share_at, &value, sizeof(value));
    Reseal(&bytes);
    auto bad = SiteModel::Deserialize(bytes, "share.fabloc");
    EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss) << value;
    EXPECT_THAT(bad.status().message(), HasSubstr("share.fabloc"));
    EXPECT_THAT(bad.status().message(), HasSubstr("walked-network share or gate"));
  }
  // The second polyline made to start past the points: the first then ends past them.
  std::string bytes = model.Serialize();
  const uint32_t past = 9;
  std::memcpy(bytes.data() + bytes.size() - kTrailerBytes - sizeof(uint32_t), &past, sizeof(past));
  Reseal(&bytes);
  auto bad = SiteModel::Deserialize(bytes, "network.fabloc");
  EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(bad.status().message(), HasSubstr("walked network: polyline 0 does not start"));
}

// Version 1 files (before the posterior's fingerprint weight) still load, with the weight 0 they
// were tuned with, and are written back as the current version.
TEST(ModelFileTest, VersionOneFileLoadsWithoutFingerprintWeight) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  uint32_t version = 0;
  const std::string current = model->Serialize();
  std::memcpy(&version, current.data() + 8, sizeof(version));
  ASSERT_EQ(version, 11u) << "the layout in docs/model-format.md changed";
  std::string old = AsVersionTwo(*model);
  old.erase(kFingerprintWeightOffset, 2 * sizeof(double));  // fingerprint weight, position temperature
  version = 1;
  std::memcpy(old.data() + 8, &version, sizeof(version));
  Reseal(&old);
  auto loaded = SiteModel::Deserialize(old, "v1.fabloc");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  const std::string rewritten = (*loaded)->Serialize();
  std::memcpy(&version, rewritten.data() + 8, sizeof(version));
  EXPECT_EQ(version, 11u);
  double weight = -1.0;
  std::memcpy(&weight, rewritten.data() + kFingerprintWeightOffset, sizeof(weight));
  EXPECT_EQ(weight, 0.0);
  // The position follows the decision's temperature, as version 1 answered.
  double temperature = -1.0, position_temperature = -2.0;
  std::memcpy(&temperature, rewritten.data() + kTemperatureOffset, sizeof(temperature));
  std::memcpy(&position_temperature, rewritten.data() + kFingerprintWeightOffset + sizeof(double),
              sizeof(position_temperature));
  EXPECT_EQ(position_temperature, temperature);
  LocalizeOptions top1;
  top1.answer = AnswerMode::kTop1;
  top1.top_k = 3;
  auto scans = testing::MakeSyntheticSite({});
  for (size_t i = 0; i < scans.size(); i += 5) {
    auto a = model->Localize(scans[i].readings, top1);
    auto b = (*loaded)->Localize(scans[i].readings, top1);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->location.x, b->location.x);
    EXPECT_EQ(a->matches[0].log_likelihood, b->matches[0].log_likelihood);
  }
}

TEST(ModelFileTest, StructuralCorruptionBehindAValidChecksumIsRejected) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  const std::string original = model->Serialize();
  const size_t parents = ParentArrayOffset(*model);
  const uint64_t m = model->info().features;
  uint64_t stored_count = 0;
  std::memcpy(&stored_count, original.data() + parents, sizeof(stored_count));
  ASSERT_EQ(stored_count, m) << "the layout in docs/model-format.md changed";

  auto set_parent = [&](uint32_t feature, int32_t parent) {
    std::string bytes = original;
    std::memcpy(bytes.data() + parents + 8 + 4 * feature, &parent, sizeof(parent));
    Reseal(&bytes);
    return SiteModel::Deserialize(bytes, "tree.fabloc");
  };
  auto out_of_range = set_parent(1, static_cast<int32_t>(m));
  EXPECT_EQ(out_of_range.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(out_of_range.status().message(), HasSubstr("parent out of range"));
  auto self_loop = set_parent(3, 3);
  EXPECT_EQ(self_loop.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(self_loop.status().message(), HasSubstr("cycle"));

  std::string trailing = original;
  trailing.insert(trailing.size() - kTrailerBytes, "x");
  Reseal(&trailing);
  auto extra = SiteModel::Deserialize(trailing, "trailing.fabloc");
  EXPECT_EQ(extra.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(extra.status().message(), HasSubstr("trailing"));

  std::string pzge = original;
  const double bad = 1.5;
  std::memcpy(pzge.data() + kHeaderBytes + 8 + 8 + 4, &bad, sizeof(bad));
  Reseal(&pzge);
  auto options = SiteModel::Deserialize(pzge, "options.fabloc");
  EXPECT_EQ(options.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(options.status().message(), HasSubstr("options out of range"));

  std::string weight = original;
  const double negative = -1.0;
  std::memcpy(weight.data() + kFingerprintWeightOffset, &negative, sizeof(negative));
  Reseal(&weight);
  EXPECT_EQ(SiteModel::Deserialize(weight, "weight.fabloc").status().code(), StatusCode::kDataLoss);
}

TEST(ModelFileTest, MissingFileIsNotFoundNamingThePath) {
  const std::string path = "/nonexistent-dir/fabloc/site.fabloc";
  auto loaded = LoadModelFile(path);
  EXPECT_EQ(loaded.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(loaded.status().message(), HasSubstr(path));
}

TEST(ModelFileTest, AtomicWriteReplacesTheFileAndLeavesNoTemporary) {
  auto model = TrainSmallSite();
  ASSERT_NE(model, nullptr);
  TempDir dir;
  const std::string path = dir.File("site.fabloc");
  WriteRaw(path, "old contents");
  ASSERT_TRUE(SaveModelFile(*model, path).ok());
  auto loaded = LoadModelFile(path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  size_t entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::filesystem::path(path).parent_path())) {
    ++entries;
    EXPECT_EQ(entry.path().filename(), "site.fabloc");
  }
  EXPECT_EQ(entries, 1u);
  EXPECT_FALSE(WriteFileAtomically("/nonexistent-dir/fabloc/site.fabloc", "x").ok());
}

}  // namespace
}  // namespace fabloc
