// The field's standard baseline: weighted kNN fingerprinting (Torres-Sospedra et al., ESWA 2015).
//
// Scans use the "powed" representation: an RSSI r (not heard = min_rssi - 1) becomes
// ((r - min_rssi + 1) / (-min_rssi + 1))^beta with beta = e, 0 when not heard; distances are
// Sorensen (Bray-Curtis). The building is the weighted vote of the k nearest, then the floor among
// the neighbours in that building, then the position is the weighted mean of the neighbours on that
// floor. Weights are 1 / (distance + 1e-6). The search for the k nearest is exact but scores
// exactly only the few scans that can still matter (knn.cc).
#pragma once

#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "core/features.h"
#include "core/scan.h"
#include "core/status.h"

namespace fabloc {

struct KnnOptions {
  int k = 11;
  double min_rssi_dbm = -104.0;  // weakest RSSI in the representation; weaker readings clamp to it
  double beta = 2.718281828459045;
};

// The "powed" representation of one RSSI reading: ((r - min + 1) / (-min + 1))^beta with r clamped
// to [min_rssi_dbm, 0]. Shared with the engine's own fingerprint distances (fingerprint_distance.h).
double PowedRssi(double rssi_dbm, double min_rssi_dbm, double beta);

struct KnnAnswer {
  Location location;
  int32_t unknown_bssids = 0;
  // Each floor of the answered building that a neighbour is on, with that floor's share of the
  // building's neighbours' weight (the floor vote; shares add up to 1).
  std::vector<std::pair<int32_t, double>> floor_votes;
  // The mean Sorensen distance of the k nearest training scans (how well the survey explains the scan).
  double mean_distance = 1.0;
};

// One of the k nearest training scans: its index in the training scans, its Sorensen distance to
// the query and its weight in the votes and the position.
struct KnnNeighbour {
  uint32_t scan = 0;
  double distance = 0.0;
  double weight = 0.0;
};

// A fingerprint database. Thread-safe after construction (queries are const).
class KnnLocalizer {
 public:
  // Builds the database from every training scan (vocabulary: every BSSID heard in them).
  static StatusOr<std::unique_ptr<KnnLocalizer>> Build(const std::vector<LabelledScan>& scans,
                                                       const KnnOptions& options);
  ~KnnLocalizer();

  // Rejects NaN/Inf RSSI and duplicate BSSIDs; a scan with no known BSSID is an error.
  StatusOr<KnnAnswer> Localize(const std::vector<Reading>& readings) const;
  // The answer at the best of `shifts_db` (dB added to every reading's RSSI, as phones of another
  // gain read the same signals): the first of them, in order, whose k nearest have the least
  // mean_distance. Exactly Localize's answer to that shifted copy of the readings, found by one
  // search at every shift at once (knn.cc). The errors are Localize's on `readings` as given; a
  // shift that makes a reading non-finite is not tried. 1 to kMaxShifts shifts.
  static constexpr size_t kMaxShifts = 8;
  StatusOr<KnnAnswer> LocalizeAtBestShift(const std::vector<Reading>& readings,
                                          std::span<const double> shifts_db) const;
  // The k nearest training scans behind Localize's answer, nearest first (ties: lower index
  // first); the same errors.
  StatusOr<std::vector<KnnNeighbour>> Neighbours(const std::vector<Reading>& readings) const;
  // The database's memory: it grows as the training readings do (linear in the site).
  size_t MemoryBytes() const;

 private:
  struct Impl;
  explicit KnnLocalizer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace fabloc
