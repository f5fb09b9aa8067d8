// The place database: every known place's thermometer levels and location, and the inverted index.
//
// Places are single scans (the paper's protocol). Entries [0, num_places) are the places a query is
// matched against; entries [num_places, size()) are the "sample" places of the new-place hypothesis
// (OpenFABMAP's SAMPLED option: the environment scans, held apart from the places), scored the same
// way but never answered; their locations let the new-place hypothesis leave out the samples taken
// where the query seems to be (answer.h).
// The index lists, per access point, every entry that hears it with its level: a query only visits
// the access points whose features it (or a feature's tree parent) sets. Immutable after Build.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "core/features.h"
#include "core/scan.h"

namespace fabloc {

class PlaceDatabase {
 public:
  PlaceDatabase() = default;

  // `places` then `samples`, with their locations (`sample_locations` empty or one per sample).
  // num_aps bounds every ApLevel::ap.
  static PlaceDatabase Build(const std::vector<EncodedScan>& places, std::vector<Location> locations,
                             const std::vector<EncodedScan>& samples, uint32_t num_aps,
                             std::vector<Location> sample_locations = {});

  uint32_t num_places() const { return num_places_; }
  uint32_t size() const { return static_cast<uint32_t>(offsets_.size() - 1); }
  uint32_t num_aps() const { return num_aps_; }

  // Levels of entry e, sorted by access point.
  const ApLevel* levels_begin(uint32_t e) const { return levels_.data() + offsets_[e]; }
  const ApLevel* levels_end(uint32_t e) const { return levels_.data() + offsets_[e + 1]; }
  const Location& location(uint32_t place) const { return locations_[place]; }
  const std::vector<Location>& locations() const { return locations_; }
  // The distinct (building, floor) pairs of the places, in order of first appearance, and the index
  // into them of each place's: the answer sums and filters places by floor through these.
  const std::vector<std::pair<int32_t, int32_t>>& floors() const { return floors_; }
  const uint32_t* floor_of_place() const { return floor_of_place_.data(); }
  // Whether some place lies on this building's floor.
  bool HasFloor(int32_t building, int32_t floor) const;
  // The indices into floors() of `building`'s floors, increasing (empty when it has none): an
  // answer weighs one building's floors without a pass over the site's.
  std::pair<const uint32_t*, const uint32_t*> FloorsOf(int32_t building) const;
  // The distinct buildings of the places, increasing.
  const std::vector<int32_t>& buildings() const { return floor_buildings_; }
  // Locations of the samples (entry num_places() + i), or empty when unknown (older model files).
  const std::vector<Location>& sample_locations() const { return sample_locations_; }

  // Postings of access point `ap`: entries [posting_begin, posting_end) of posting_entry/level.
  uint32_t posting_begin(uint32_t ap) const { return ap_offsets_[ap]; }
  uint32_t posting_end(uint32_t ap) const { return ap_offsets_[ap + 1]; }
  // The end of the places' postings of `ap`, where its samples' begin (postings are sorted by entry).
  uint32_t posting_places_end(uint32_t ap) const { return places_end_[ap]; }
  const uint32_t* posting_entry() const { return posting_entry_.data(); }
  const uint8_t* posting_level() const { return posting_level_.data(); }

  size_t MemoryBytes() const;

  // Raw arrays, for the model file.
  const std::vector<uint32_t>& offsets() const { return offsets_; }
  const std::vector<ApLevel>& levels() const { return levels_; }
  static PlaceDatabase FromArrays(std::vector<uint32_t> offsets, std::vector<ApLevel> levels,
                                  std::vector<Location> locations, uint32_t num_places, uint32_t num_aps,
                                  std::vector<Location> sample_locations = {});

 private:
  void BuildIndex();
  void BuildFloors();

  uint32_t num_places_ = 0;
  uint32_t num_aps_ = 0;
  std::vector<uint32_t> offsets_{0};
  std::vector<ApLevel> levels_;
  std::vector<Location> locations_;
  std::vector<Location> sample_locations_;
  std::vector<std::pair<int32_t, int32_t>> floors_;
  std::vector<uint32_t> floor_of_place_;
  std::vector<int32_t> floor_buildings_;  // the buildings, increasing; building i's floors:
  std::vector<uint32_t> building_floor_offsets_;  // building_floors_[offsets[i] .. offsets[i + 1])
  std::vector<uint32_t> building_floors_;
  std::vector<uint32_t> ap_offsets_;
  std::vector<uint32_t> places_end_;
  std::vector<uint32_t> posting_entry_;
  std::vector<uint8_t> posting_level_;
};

}  // namespace fabloc
