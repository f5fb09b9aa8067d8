// Vocabulary and thermometer encoding; see features.h.
#include "core/features.h"

#include "core/bssid.h"

#include <algorithm>
#include <cmath>
#include <set>

namespace fabloc {

int BinOptions::ResolvedCount() const {
  if (count > 0) return count;
  return static_cast<int>(std::lround(-lower_dbm / width_dbm));
}

Status BinOptions::Validate() const {
  if (!std::isfinite(lower_dbm) || lower_dbm >= 0.0 || lower_dbm < -200.0) {
    return Status::InvalidArgument("bins.lower_dbm must be in [-200, 0), got " + std::to_string(lower_dbm));
  }
  if (!std::isfinite(width_dbm) || width_dbm < 0.5 || width_dbm > 50.0) {
    return Status::InvalidArgument("bins.width_dbm must be in [0.5, 50], got " + std::to_string(width_dbm));
  }
  if (count < 0 || count > 255) {
    return Status::InvalidArgument("bins.count must be in [0, 255], got " + std::to_string(count));
  }
  int resolved = ResolvedCount();
  if (resolved < 1 || resolved > 255) {
    return Status::InvalidArgument("bins: lower_dbm and width_dbm give " + std::to_string(resolved) +
                                   " bins; 1..255 are allowed");
  }
  return Status::Ok();
}

Vocabulary::Vocabulary(std::vector<std::string> bssids) : bssids_(std::move(bssids)) {
  index_.reserve(bssids_.size());
  for (size_t i = 0; i < bssids_.size(); ++i) {
    if (NeedsCanonicalBssid(bssids_[i])) bssids_[i] = CanonicalBssid(bssids_[i]);
    index_.emplace(bssids_[i], static_cast<int32_t>(i));
  }
}

int32_t Vocabulary::Find(const std::string& bssid) const {
  auto it = index_.find(bssid);
  if (it == index_.end() && NeedsCanonicalBssid(bssid)) it = index_.find(CanonicalBssid(bssid));
  return it == index_.end() ? -1 : it->second;
}

size_t Vocabulary::MemoryBytes() const {
  size_t bytes = 0;
  for (const std::string& b : bssids_) bytes += sizeof(std::string) + b.capacity() + 32;
  return bytes;
}

FeatureEncoder::FeatureEncoder(Vocabulary vocabulary, BinOptions bins)
    : vocabulary_(std::move(vocabulary)), bins_(bins), bins_per_ap_(bins.ResolvedCount()) {}

int FeatureEncoder::Level(double rssi_dbm) const {
  double steps = std::floor((rssi_dbm - bins_.lower_dbm) / bins_.width_dbm + 1e-9);
  if (steps < 0.0) return 0;
  return static_cast<int>(std::min<double>(steps + 1.0, bins_per_ap_));
}

StatusOr<EncodedScan> FeatureEncoder::Encode(const std::vector<Reading>& readings) const {
  EncodedScan scan;
  scan.levels.reserve(readings.size());
  for (size_t r = 0; r < readings.size(); ++r) {
    const Reading& reading = readings[r];
    if (!std::isfinite(reading.rssi_dbm)) {
      return Status::InvalidArgument("readings[" + std::to_string(r) + "] (bssid \"" + reading.bssid +
                                     "\"): rssi_dbm must be a finite number");
    }
    int32_t ap = vocabulary_.Find(reading.bssid);
    if (ap < 0) {
      ++scan.unknown_bssids;
      continue;
    }
    ++scan.known_readings;
    int level = Level(reading.rssi_dbm);
    scan.levels.push_back({static_cast<uint32_t>(ap), static_cast<uint8_t>(level)});
  }
  std::sort(scan.levels.begin(), scan.levels.end(),
            [](const ApLevel& a, const ApLevel& b) { return a.ap < b.ap; });
  for (size_t i = 1; i < scan.levels.size(); ++i) {
    if (scan.levels[i].ap == scan.levels[i - 1].ap) {
      return Status::InvalidArgument("readings: bssid \"" + vocabulary_.bssids()[scan.levels[i].ap] +
                                     "\" appears more than once");
    }
  }
  scan.levels.erase(std::remove_if(scan.levels.begin(), scan.levels.end(),
                                   [](const ApLevel& l) { return l.level == 0; }),
                    scan.levels.end());
  return scan;
}

std::vector<uint32_t> FeatureEncoder::SetFeatures(const EncodedScan& scan) const {
  std::vector<uint32_t> features;
  for (const ApLevel& l : scan.levels) {
    uint32_t first = l.ap * static_cast<uint32_t>(bins_per_ap_);
    for (uint32_t b = 0; b < l.level; ++b) features.push_back(first + b);
  }
  return features;
}

Vocabulary VocabularyFromScans(const std::vector<LabelledScan>& scans) {
  std::set<std::string> seen;
  for (const LabelledScan& scan : scans) {
    for (const Reading& r : scan.readings) seen.insert(CanonicalBssid(r.bssid));
  }
  return Vocabulary(std::vector<std::string>(seen.begin(), seen.end()));
}

}  // namespace fabloc
