// Turning a scan into FAB-MAP's binary features: the site vocabulary and thermometer bins.
//
// Feature a*k + b (access point a, bin b of k) is 1 when access point a was heard with
// RSSI >= lower + b * width. Because the code is a thermometer, the set bins of one access point are
// always a prefix, so a scan is stored sparsely as (access point, level) pairs where level is the
// number of set bins (1..k). A reading at or above the top threshold sets all k bins of its own
// access point and nothing else.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/scan.h"
#include "core/status.h"

namespace fabloc {

// Thermometer thresholds. count == 0 means "derive": round((0 - lower) / width) bins, which gives
// the paper's 22 bins at 5 dBm and 11 bins at 10 dBm from -110 dBm.
struct BinOptions {
  double lower_dbm = -110.0;
  double width_dbm = 5.0;
  int count = 0;

  // The bin count after deriving; only meaningful when Validate() is OK.
  int ResolvedCount() const;
  Status Validate() const;
};

// The access points (BSSIDs) a site knows, fixed at training time. Immutable after construction.
// MAC-48 names are kept in their canonical spelling (core/bssid.h), and Find accepts any spelling.
class Vocabulary {
 public:
  Vocabulary() = default;
  explicit Vocabulary(std::vector<std::string> bssids);

  // Index of a BSSID, or -1 when it is not in the vocabulary.
  int32_t Find(const std::string& bssid) const;
  size_t size() const { return bssids_.size(); }
  const std::vector<std::string>& bssids() const { return bssids_; }
  // Its BSSIDs and their index, estimated (a string and a hash node a BSSID).
  size_t MemoryBytes() const;

 private:
  std::vector<std::string> bssids_;
  std::unordered_map<std::string, int32_t> index_;
};

// One access point's thermometer level in a scan: bins 0 .. level-1 are set.
struct ApLevel {
  uint32_t ap = 0;
  uint8_t level = 0;
};

// A scan in feature space: levels sorted by access point, only levels > 0 kept.
struct EncodedScan {
  std::vector<ApLevel> levels;
  int32_t unknown_bssids = 0;   // readings whose BSSID is not in the vocabulary
  int32_t known_readings = 0;   // readings whose BSSID is in the vocabulary
};

// Maps scans to features. Thread-safe (immutable).
class FeatureEncoder {
 public:
  FeatureEncoder(Vocabulary vocabulary, BinOptions bins);

  // Rejects NaN/Inf RSSI and duplicate BSSIDs, naming the reading. Unknown BSSIDs are counted.
  StatusOr<EncodedScan> Encode(const std::vector<Reading>& readings) const;

  // Number of bins set by a reading of `rssi_dbm` (0 .. bins_per_ap()).
  int Level(double rssi_dbm) const;

  const Vocabulary& vocabulary() const { return vocabulary_; }
  const BinOptions& bins() const { return bins_; }
  int bins_per_ap() const { return bins_per_ap_; }
  size_t num_features() const { return vocabulary_.size() * static_cast<size_t>(bins_per_ap_); }

  // The indices of the set features of an encoded scan, ascending.
  std::vector<uint32_t> SetFeatures(const EncodedScan& scan) const;

 private:
  Vocabulary vocabulary_;
  BinOptions bins_;
  int bins_per_ap_ = 0;
};

// The vocabulary of a training set: every BSSID heard in it (MAC-48 spellings merged), sorted.
Vocabulary VocabularyFromScans(const std::vector<LabelledScan>& scans);

}  // namespace fabloc
