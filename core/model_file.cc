// The versioned, checksummed binary model format (docs/model-format.md) and atomic file writes.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>

#include "core/bssid.h"
#include "core/site_model_impl.h"
#include "core/track_token.h"

namespace fabloc {
namespace {

constexpr char kMagic[8] = {'F', 'A', 'B', 'L', 'O', 'C', 'M', '\n'};
// Version 2 added the posterior answer's fingerprint weight and position temperature; version 1
// files load with weight 0 and one temperature for both (the FAB-MAP posterior they were tuned with).
// Version 3 added the accuracy radii; older files load without them (accuracy_m 0, "unknown").
// Version 4 added the tracking filter's parameters after the places; older files load with the
// filter off (their sites never had it fitted), so a tracked scan is answered alone.
// Version 5 added the posterior position's share of the kNN position and the new-place
// probability's fit on the nearest fingerprint distance after the tracking parameters; older files
// load with share 0 and slope 0, answering as before (FAB-MAP's own new-place hypothesis).
// Version 6 added the tracked answer's share of the single-scan position, the heading weight and
// the places' survey headings after the version 5 fields; older files load with share 0 and no
// headings, the filter's position alone, as they answered.
// Version 7 added the posterior position's share of the raw-RSSI kNN position and the training
// scans' raw readings it is computed from (knn_position.h) after the version 6 fields; older files
// load with share 0 and no kNN database, answering as before.
// Version 8 added the weight of the raw-RSSI kNN floor vote (knn_floor_vote.h) and the range of the
// kNN answer's RSSI shift search (knn_gain_offset.h) after the version 7 fields; older files load
// with weight 0 and range 0, answering as they did.
// Version 9 added the posterior answer's accuracy radii by the nearest fingerprint distance
// (answer.h) after the version 8 fields, then the tracked answers' radii by spread (track_filter.h);
// older files load without them, their radii by the spread the single-scan answers were calibrated on.
// Version 10 added the tracking smoother's answer error in single-scan accuracy radii
// (TrackParams::noise_per_radius) after the version 9 fields; older files load with 0 (one error
// for every scan), as they answered.
// Version 11 added the walked-network matching's share and gate (TrackParams::network_share) and the
// site's walked network (walked_network.h) after the version 10 fields; older files load with the
// matching off and no network (RefitTrackFilter derives one from the training walks).
constexpr uint32_t kFormatVersion = 11;
// The widest kNN offset range a file may hold: phones' gains differ by far less.
constexpr double kMaxKnnOffsetRangeDb = 40.0;
constexpr uint32_t kOldestReadableVersion = 1;
constexpr size_t kHeaderBytes = 8 + 4 + 4 + 8;  // magic, version, reserved, payload length
constexpr size_t kTrailerBytes = 4;             // CRC-32 of header and payload

class Writer {
 public:
  template <typename T>
  void Put(const T& value) {
    const char* p = reinterpret_cast<const char*>(&value);
    out_.append(p, sizeof(T));
  }
  template <typename T>
  void PutArray(const std::vector<T>& values) {
    Put<uint64_t>(values.size());
    out_.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
  }
  void PutString(const std::string& s) {
    Put<uint32_t>(static_cast<uint32_t>(s.size()));
    out_.append(s);
  }
  void PutCalibration(const AccuracyCalibration& c) {
    Put<uint32_t>(static_cast<uint32_t>(c.radius_m.size()));
    for (double e : c.key_edges) Put(e);
    for (double r : c.radius_m) Put(r);
  }
  std::string& bytes() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(std::string_view bytes, std::string_view source) : bytes_(bytes), source_(source) {}
  template <typename T>
  bool Get(T* value) {
    if (bytes_.size() - pos_ < sizeof(T)) return Fail("truncated");
    std::memcpy(value, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  template <typename T>
  bool GetArray(std::vector<T>* values, uint64_t max_count) {
    uint64_t n = 0;
    if (!Get(&n)) return false;
    if (n > max_count || n > (bytes_.size() - pos_) / sizeof(T)) return Fail("array length out of range");
    values->resize(n);
    if (n > 0) std::memcpy(values->data(), bytes_.data() + pos_, n * sizeof(T));  // data() may be null
    pos_ += n * sizeof(T);
    return true;
  }
  bool GetString(std::string* s) {
    uint32_t n = 0;
    if (!Get(&n)) return false;
    if (n > bytes_.size() - pos_ || n > 4096) return Fail("string length out of range");
    // A fresh string holds exactly n characters (assign into the default one would double its
    // capacity), as the trained model's copies do.
    *s = std::string(bytes_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  bool GetCalibration(AccuracyCalibration* c) {
    uint32_t bins = 0;
    if (!Get(&bins)) return false;
    if (bins > 64) return Fail("accuracy bin count out of range");
    c->key_edges.resize(bins > 0 ? bins - 1 : 0);
    c->radius_m.resize(bins);
    for (double& e : c->key_edges) {
      if (!Get(&e)) return false;
    }
    for (double& r : c->radius_m) {
      if (!Get(&r)) return false;
    }
    return true;
  }
  bool Fail(const std::string& what) {
    if (error_.empty()) error_ = what + " at byte " + std::to_string(pos_);
    return false;
  }
  bool done() const { return pos_ == bytes_.size(); }
  size_t remaining() const { return bytes_.size() - pos_; }
  Status error() const { return Status::DataLoss(std::string(source_) + ": corrupt model file: " + error_); }

 private:
  std::string_view bytes_;
  std::string_view source_;
  size_t pos_ = 0;
  std::string error_;
};

bool ValidProbabilities(const std::vector<double>& p) {
  for (double x : p) {
    if (!(x > 0.0 && x < 1.0)) return false;
  }
  return true;
}

// Every parent chain ends at a root: no feature is its own ancestor.
bool IsForest(const std::vector<int32_t>& parent) {
  std::vector<uint8_t> state(parent.size(), 0);  // 0 unseen, 1 on the current path, 2 known good
  std::vector<size_t> path;
  for (size_t i = 0; i < parent.size(); ++i) {
    size_t f = i;
    path.clear();
    while (state[f] == 0) {
      state[f] = 1;
      path.push_back(f);
      if (parent[f] < 0) break;
      f = static_cast<size_t>(parent[f]);
    }
    if (state[f] == 1 && parent[f] >= 0) return false;
    for (size_t g : path) state[g] = 2;
  }
  return true;
}

}  // namespace

std::string SiteModel::Serialize() const {
  const Impl& m = *impl_;
  Writer w;
  w.bytes().append(kMagic, sizeof(kMagic));
  w.Put<uint32_t>(kFormatVersion);
  w.Put<uint32_t>(0);
  w.Put<uint64_t>(0);  // payload length, patched below
  const ModelInfo& info = m.info;
  w.Put(info.bins.lower_dbm);
  w.Put(info.bins.width_dbm);
  w.Put<int32_t>(info.bins.count);
  w.Put(m.detector.pzge);
  w.Put(m.detector.pzgne);
  w.Put(m.answer.temperature);
  w.Put<int32_t>(m.answer.position_places);
  w.Put(m.answer.new_place_prior);
  w.Put(m.answer.fingerprint_weight);
  w.Put(m.answer.position_temperature);
  w.Put(m.answer.new_place_exclusion_m);
  w.PutCalibration(m.answer.accuracy);
  w.PutCalibration(m.answer.top1_accuracy);
  w.Put<uint8_t>(info.tuned ? 1 : 0);
  w.Put<uint64_t>(info.seed);
  w.Put<int64_t>(info.trained_at_unix_ms);
  w.Put<uint32_t>(info.training_scans);
  const auto& bssids = m.encoder.vocabulary().bssids();
  w.Put<uint32_t>(static_cast<uint32_t>(bssids.size()));
  for (const std::string& b : bssids) w.PutString(b);
  w.Put<uint32_t>(m.tree.num_samples);
  w.PutArray(m.tree.parent);
  w.PutArray(m.tree.marginal);
  w.PutArray(m.tree.given_parent_off);
  w.PutArray(m.tree.given_parent_on);
  w.Put<uint32_t>(m.places.num_places());
  w.PutArray(m.places.offsets());
  std::vector<uint32_t> level_aps;
  std::vector<uint8_t> level_values;
  for (const ApLevel& l : m.places.levels()) {
    level_aps.push_back(l.ap);
    level_values.push_back(l.level);
  }
  w.PutArray(level_aps);
  w.PutArray(level_values);
  w.PutArray(m.places.locations());
  w.PutArray(m.places.sample_locations());
  w.Put<uint8_t>(m.track.enabled ? 1 : 0);
  for (double v : {m.track.speed_mps, m.track.min_sigma_m, m.track.floor_penalty, m.track.building_penalty,
                   m.track.evidence_scale, m.track.mix, m.track.reset_support}) {
    w.Put(v);
  }
  w.Put<uint8_t>(m.track.smooth ? 1 : 0);
  for (double v : {m.track.accel_sigma, m.track.measurement_sigma_m, m.track.gate}) w.Put(v);
  w.Put(m.answer.position_knn_blend);
  w.Put(m.answer.new_place_offset);
  w.Put(m.answer.new_place_slope);
  w.Put(m.track.single_share);
  w.Put(m.track.heading_weight);
  w.PutArray(m.place_headings);
  w.Put(m.answer.raw_knn_share);
  // The kNN scans only where the answer uses them: a site with share 0 and floor vote 0 stores none.
  const KnnScans none;
  const KnnScans& knn = UsesRawKnn(m.answer) ? m.knn_scans : none;
  w.PutArray(knn.offsets);
  w.PutArray(knn.aps);
  w.PutArray(knn.rssi_dbm);
  w.PutArray(knn.locations);
  w.Put(m.answer.knn_floor_weight);
  w.Put(m.answer.knn_offset_range_db);
  w.PutCalibration(m.answer.nearest_accuracy);
  w.Put(m.answer.nearest_accuracy.top_scale_key);
  w.PutCalibration(m.track.accuracy);
  w.Put<uint8_t>(m.track.accuracy_relative ? 1 : 0);
  w.Put(m.track.noise_per_radius);
  w.Put(m.track.network_share);
  w.Put(m.track.network_gate_m);
  w.PutArray(m.walked_network.points());
  w.PutArray(m.walked_network.starts());
  std::string& bytes = w.bytes();
  const uint64_t payload = bytes.size() - kHeaderBytes;
  std::memcpy(bytes.data() + 16, &payload, sizeof(payload));
  const uint32_t crc = static_cast<uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size())));
  w.Put(crc);
  return std::move(bytes);
}

StatusOr<std::shared_ptr<const SiteModel>> SiteModel::Deserialize(std::string_view bytes,
                                                                  std::string_view source) {
  const std::string name(source);
  if (bytes.size() < kHeaderBytes + kTrailerBytes || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return Status::DataLoss(name + ": not a fabloc model file (bad magic or too short)");
  }
  uint32_t version = 0;
  uint64_t payload = 0;
  std::memcpy(&version, bytes.data() + 8, sizeof(version));
  std::memcpy(&payload, bytes.data() + 16, sizeof(payload));
  if (version < kOldestReadableVersion || version > kFormatVersion) {
    return Status::DataLoss(name + ": model format version " + std::to_string(version) +
                            " is not supported (this build reads " + std::to_string(kOldestReadableVersion) + " to " +
                            std::to_string(kFormatVersion) + ")");
  }
  if (payload != bytes.size() - kHeaderBytes - kTrailerBytes) {
    return Status::DataLoss(name + ": truncated model file (" + std::to_string(bytes.size()) + " bytes, header says " +
                            std::to_string(payload + kHeaderBytes + kTrailerBytes) + ")");
  }
  uint32_t stored_crc = 0;
  std::memcpy(&stored_crc, bytes.data() + bytes.size() - kTrailerBytes, sizeof(stored_crc));
  const uint32_t crc = static_cast<uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size() - kTrailerBytes)));
  if (crc != stored_crc) return Status::DataLoss(name + ": model file checksum mismatch (corrupted)");

  Reader r(bytes.substr(kHeaderBytes, payload), source);
  auto impl = std::make_shared<Impl>();
  ModelInfo& info = impl->info;
  uint8_t tuned = 0;
  uint32_t vocab_size = 0, num_places = 0;
  bool ok = r.Get(&info.bins.lower_dbm) && r.Get(&info.bins.width_dbm) && r.Get(&info.bins.count) &&
            r.Get(&impl->detector.pzge) && r.Get(&impl->detector.pzgne) && r.Get(&impl->answer.temperature) &&
            r.Get(&impl->answer.position_places) && r.Get(&impl->answer.new_place_prior) &&
            (version < 2 || (r.Get(&impl->answer.fingerprint_weight) && r.Get(&impl->answer.position_temperature))) &&
            (version < 3 || (r.Get(&impl->answer.new_place_exclusion_m) && r.GetCalibration(&impl->answer.accuracy) &&
                             r.GetCalibration(&impl->answer.top1_accuracy))) &&
            r.Get(&tuned) &&
            r.Get(&info.seed) && r.Get(&info.trained_at_unix_ms) &&
            r.Get(&info.training_scans) && r.Get(&vocab_size);
  if (!ok) return r.error();
  if (version < 3) impl->answer.new_place_exclusion_m = 0.0;
  if (version < 2) {
    impl->answer.fingerprint_weight = 0.0;
    impl->answer.position_temperature = impl->answer.temperature;
  }
  if (!info.bins.Validate().ok() || !impl->detector.Validate().ok() || !(impl->answer.temperature > 0.0) ||
      !std::isfinite(impl->answer.temperature) || !(impl->answer.new_place_prior >= 0.0) ||
      !(impl->answer.new_place_prior < 1.0) || impl->answer.position_places < 1 || !(impl->answer.fingerprint_weight >= 0.0) ||
      !std::isfinite(impl->answer.fingerprint_weight) || !(impl->answer.position_temperature > 0.0) ||
      !std::isfinite(impl->answer.position_temperature) || !impl->answer.accuracy.Valid() ||
      !(impl->answer.new_place_exclusion_m >= 0.0) || !std::isfinite(impl->answer.new_place_exclusion_m) ||
      !impl->answer.top1_accuracy.Valid() || vocab_size > (1u << 24) ||
      vocab_size > r.remaining() / sizeof(uint32_t)) {  // each BSSID takes a length at least
    return Status::DataLoss(name + ": corrupt model file: options out of range");
  }
  std::vector<std::string> bssids(vocab_size);
  for (auto& b : bssids) {
    if (!r.GetString(&b)) return r.error();
    // Files written before BSSIDs had one spelling may hold "AA:BB:CC:00:00:01"; it loads as the
    // canonical "aa:bb:cc:00:00:01", the spelling every scan is looked up in.
    b = CanonicalBssid(b);
  }
  if (std::set<std::string>(bssids.begin(), bssids.end()).size() != bssids.size()) {
    return Status::DataLoss(name +
                            ": corrupt model file: duplicate BSSID in vocabulary (MAC-48 "
                            "addresses compared in one spelling)");
  }
  impl->encoder = FeatureEncoder(Vocabulary(std::move(bssids)), info.bins);
  const uint64_t m = impl->encoder.num_features();
  ChowLiuTree& tree = impl->tree;
  std::vector<uint32_t> offsets;
  std::vector<uint32_t> level_aps;
  std::vector<uint8_t> level_values;
  std::vector<Location> locations, sample_locations;
  ok = r.Get(&tree.num_samples) && r.GetArray(&tree.parent, m) && r.GetArray(&tree.marginal, m) &&
       r.GetArray(&tree.given_parent_off, m) && r.GetArray(&tree.given_parent_on, m) && r.Get(&num_places) &&
       r.GetArray(&offsets, bytes.size()) && r.GetArray(&level_aps, bytes.size()) &&
       r.GetArray(&level_values, bytes.size()) && r.GetArray(&locations, bytes.size()) &&
       (version < 3 || r.GetArray(&sample_locations, bytes.size()));
  if (!ok) return r.error();
  if (version >= 4) {
    uint8_t enabled = 0, smooth = 0;
    TrackParams& t = impl->track;
    ok = r.Get(&enabled) && r.Get(&t.speed_mps) && r.Get(&t.min_sigma_m) && r.Get(&t.floor_penalty) &&
         r.Get(&t.building_penalty) && r.Get(&t.evidence_scale) && r.Get(&t.mix) && r.Get(&t.reset_support) &&
         r.Get(&smooth) && r.Get(&t.accel_sigma) && r.Get(&t.measurement_sigma_m) && r.Get(&t.gate);
    if (!ok) return r.error();
    t.enabled = enabled != 0;
    t.smooth = smooth != 0;
    if (enabled > 1 || smooth > 1 || !t.Validate().ok()) {
      return Status::DataLoss(name + ": corrupt model file: tracking parameters out of range");
    }
  } else {
    impl->track.enabled = false;
  }
  AnswerOptions& answer = impl->answer;
  if (version >= 5) {
    if (!r.Get(&answer.position_knn_blend) || !r.Get(&answer.new_place_offset) || !r.Get(&answer.new_place_slope)) {
      return r.error();
    }
    if (!(answer.position_knn_blend >= 0.0) || !(answer.position_knn_blend <= 1.0)) {
      return Status::DataLoss(name + ": corrupt model file: kNN position share out of [0, 1]");
    }
    if (!std::isfinite(answer.new_place_offset) || !std::isfinite(answer.new_place_slope) ||
        !(answer.new_place_slope >= 0.0)) {
      return Status::DataLoss(name + ": corrupt model file: new-place offset or slope out of range");
    }
  } else {
    answer.position_knn_blend = 0.0;
    answer.new_place_offset = 0.0;
    answer.new_place_slope = 0.0;
  }
  if (version >= 6) {
    if (!r.Get(&impl->track.single_share) || !r.Get(&impl->track.heading_weight) ||
        !r.GetArray(&impl->place_headings, bytes.size())) {
      return r.error();
    }
    if (!impl->track.Validate().ok()) {
      return Status::DataLoss(name + ": corrupt model file: tracked single-scan share or heading weight out of range");
    }
    if (!impl->place_headings.empty() && impl->place_headings.size() != num_places) {
      return Status::DataLoss(name + ": corrupt model file: " + std::to_string(impl->place_headings.size()) +
                              " place headings for " + std::to_string(num_places) + " places");
    }
    for (float h : impl->place_headings) {
      if (!std::isnan(h) && !(std::abs(h) <= 3.2f)) {
        return Status::DataLoss(name + ": corrupt model file: a place heading out of [-pi, pi]");
      }
    }
  } else {
    impl->track.single_share = 0.0;
    impl->track.heading_weight = 0.0;
  }
  if (version >= 7) {
    KnnScans& knn = impl->knn_scans;
    if (!r.Get(&answer.raw_knn_share) || !r.GetArray(&knn.offsets, bytes.size()) ||
        !r.GetArray(&knn.aps, bytes.size()) || !r.GetArray(&knn.rssi_dbm, bytes.size()) ||
        !r.GetArray(&knn.locations, bytes.size())) {
      return r.error();
    }
    if (!(answer.raw_knn_share >= 0.0) || !(answer.raw_knn_share <= 1.0)) {
      return Status::DataLoss(name + ": corrupt model file: raw kNN share out of [0, 1]");
    }
    Status valid = knn.Validate(vocab_size);
    if (!valid.ok()) return Status::DataLoss(name + ": corrupt model file: " + valid.message());
    if (knn.size() > 0) {
      auto localizer = knn.BuildLocalizer(impl->encoder.vocabulary());
      if (!localizer.ok()) return Status::DataLoss(name + ": corrupt model file: " + localizer.status().message());
      impl->knn = std::move(localizer).value();
    }
  } else {
    answer.raw_knn_share = 0.0;
  }
  if (version >= 8) {
    if (!r.Get(&answer.knn_floor_weight) || !r.Get(&answer.knn_offset_range_db)) return r.error();
    if (!(answer.knn_floor_weight >= 0.0) || !(answer.knn_floor_weight <= 1.0)) {
      return Status::DataLoss(name + ": corrupt model file: kNN floor vote weight out of [0, 1]");
    }
    if (!(answer.knn_offset_range_db >= 0.0) || !(answer.knn_offset_range_db <= kMaxKnnOffsetRangeDb)) {
      return Status::DataLoss(name + ": corrupt model file: kNN offset range out of [0, " +
                              std::to_string(static_cast<int>(kMaxKnnOffsetRangeDb)) + "] dB");
    }
  } else {
    answer.knn_floor_weight = 0.0;
    answer.knn_offset_range_db = 0.0;
  }
  if (version >= 9) {
    if (!r.GetCalibration(&answer.nearest_accuracy) || !r.Get(&answer.nearest_accuracy.top_scale_key)) {
      return r.error();
    }
    if (!answer.nearest_accuracy.Valid()) {
      return Status::DataLoss(name + ": corrupt model file: nearest-distance accuracy radii out of range");
    }
    // The tracked answers' radii came last, before version 9 was released: a version 9 file written
    // before them ends here and keeps the spread radii for tracked answers, as it answered.
    uint8_t relative = 0;
    if ((version >= 10 || !r.done()) && (!r.GetCalibration(&impl->track.accuracy) || !r.Get(&relative))) {
      return r.error();
    }
    if (relative > 1) return Status::DataLoss(name + ": corrupt model file: tracked radius kind is not 0 or 1");
    impl->track.accuracy_relative = relative == 1;
    if (!impl->track.Validate().ok()) {
      return Status::DataLoss(name + ": corrupt model file: tracked accuracy radii out of range");
    }
  } else {
    answer.nearest_accuracy = AccuracyCalibration();
  }
  if (version >= 10) {
    if (!r.Get(&impl->track.noise_per_radius)) return r.error();
    if (!impl->track.Validate().ok()) {
      return Status::DataLoss(name + ": corrupt model file: tracked answer error per radius out of range");
    }
  } else {
    impl->track.noise_per_radius = 0.0;
  }
  if (version >= 11) {
    std::vector<Location> network_points;
    std::vector<uint32_t> network_starts;
    if (!r.Get(&impl->track.network_share) || !r.Get(&impl->track.network_gate_m) ||
        !r.GetArray(&network_points, bytes.size()) || !r.GetArray(&network_starts, bytes.size())) {
      return r.error();
    }
    if (!impl->track.Validate().ok()) {
      return Status::DataLoss(name + ": corrupt model file: walked-network share or gate out of range");
    }
    auto network = WalkedNetwork::FromPolylines(std::move(network_points), std::move(network_starts));
    if (!network.ok()) return Status::DataLoss(name + ": corrupt model file: " + network.status().message());
    impl->walked_network = std::move(network).value();
  } else {
    impl->track.network_share = 0.0;
  }
  if (level_aps.size() != level_values.size()) {
    return Status::DataLoss(name + ": corrupt model file: place level arrays differ in length");
  }
  std::vector<ApLevel> levels(level_aps.size());
  for (size_t j = 0; j < levels.size(); ++j) levels[j] = ApLevel{level_aps[j], level_values[j]};
  if (!r.done()) return Status::DataLoss(name + ": corrupt model file: trailing bytes after the places");
  if (tree.parent.size() != m || tree.marginal.size() != m || tree.given_parent_off.size() != m ||
      tree.given_parent_on.size() != m) {
    return Status::DataLoss(name + ": corrupt model file: tree size does not match vocabulary x bins");
  }
  for (int32_t p : tree.parent) {
    if (p < -1 || p >= static_cast<int64_t>(m)) return Status::DataLoss(name + ": corrupt model file: tree parent out of range");
    tree.num_edges += p >= 0;
  }
  if (!IsForest(tree.parent)) return Status::DataLoss(name + ": corrupt model file: tree has a cycle");
  if (!ValidProbabilities(tree.marginal) || !ValidProbabilities(tree.given_parent_off) ||
      !ValidProbabilities(tree.given_parent_on)) {
    return Status::DataLoss(name + ": corrupt model file: a tree probability is outside (0, 1)");
  }
  if (offsets.empty() || offsets.front() != 0 || offsets.back() != levels.size() || num_places == 0 ||
      num_places > offsets.size() - 1 || locations.size() != num_places ||
      (!sample_locations.empty() && sample_locations.size() != offsets.size() - 1 - num_places)) {
    return Status::DataLoss(name + ": corrupt model file: place table sizes disagree");
  }
  const int k = impl->encoder.bins_per_ap();
  for (size_t e = 0; e + 1 < offsets.size(); ++e) {
    if (offsets[e] > offsets[e + 1]) return Status::DataLoss(name + ": corrupt model file: place offsets decrease");
    for (uint32_t j = offsets[e]; j < offsets[e + 1]; ++j) {
      const ApLevel& l = levels[j];
      if (l.ap >= vocab_size || l.level < 1 || l.level > k || (j > offsets[e] && levels[j - 1].ap >= l.ap)) {
        return Status::DataLoss(name + ": corrupt model file: place " + std::to_string(e) + " has an invalid level");
      }
    }
  }
  for (const auto* group : {&locations, &sample_locations}) {
    for (const Location& loc : *group) {
      if (!std::isfinite(loc.x) || !std::isfinite(loc.y)) {
        return Status::DataLoss(name + ": corrupt model file: a place position is not finite");
      }
    }
  }
  impl->BuildChildren();
  impl->places = PlaceDatabase::FromArrays(std::move(offsets), std::move(levels), std::move(locations), num_places,
                                           vocab_size, std::move(sample_locations));
  impl->BuildTables();
  impl->BuildFingerprints();
  info.places = num_places;
  info.access_points = vocab_size;
  info.features = static_cast<uint32_t>(m);
  info.tree_edges = tree.num_edges;
  info.detector = impl->detector;
  info.tuned = tuned != 0;
  impl->track_key = TrackKeyOf(bytes);
  return std::shared_ptr<const SiteModel>(std::make_shared<SiteModel>(std::move(impl)));
}

Status WriteFileAtomically(const std::string& path, std::string_view bytes) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Status::Unavailable("cannot create " + tmp + ": " + std::strerror(errno));
  size_t written = 0;
  while (written < bytes.size()) {
    ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      Status s = Status::Unavailable("cannot write " + tmp + ": " + std::strerror(errno));
      ::close(fd);
      ::unlink(tmp.c_str());
      return s;
    }
    written += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
    return Status::Unavailable("cannot flush " + tmp + ": " + std::strerror(errno));
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    Status s = Status::Unavailable("cannot rename " + tmp + " to " + path + ": " + std::strerror(errno));
    ::unlink(tmp.c_str());
    return s;
  }
  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return Status::Ok();
}

uint32_t ModelFileFormat() { return kFormatVersion; }

Status SaveModelFile(const SiteModel& model, const std::string& path) {
  return WriteFileAtomically(path, model.Serialize());
}

StatusOr<std::shared_ptr<const SiteModel>> LoadModelFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound("cannot open model file " + path + ": " + std::strerror(errno));
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) return Status::Unavailable("cannot read model file " + path);
  return SiteModel::Deserialize(bytes, path);
}

}  // namespace fabloc
