// Building the place database and its per-access-point inverted index; see place_database.h.
#include "core/place_database.h"

#include <algorithm>

namespace fabloc {

PlaceDatabase PlaceDatabase::Build(const std::vector<EncodedScan>& places, std::vector<Location> locations,
                                   const std::vector<EncodedScan>& samples, uint32_t num_aps,
                                   std::vector<Location> sample_locations) {
  // At their exact sizes, as a loaded model's are: a vector grown by appending keeps up to twice
  // its size for the model's whole life.
  size_t total = 0;
  for (const auto* group : {&places, &samples}) {
    for (const EncodedScan& scan : *group) total += scan.levels.size();
  }
  std::vector<uint32_t> offsets{0};
  std::vector<ApLevel> levels;
  offsets.reserve(places.size() + samples.size() + 1);
  levels.reserve(total);
  for (const auto* group : {&places, &samples}) {
    for (const EncodedScan& scan : *group) {
      levels.insert(levels.end(), scan.levels.begin(), scan.levels.end());
      offsets.push_back(static_cast<uint32_t>(levels.size()));
    }
  }
  return FromArrays(std::move(offsets), std::move(levels), std::move(locations),
                    static_cast<uint32_t>(places.size()), num_aps, std::move(sample_locations));
}

PlaceDatabase PlaceDatabase::FromArrays(std::vector<uint32_t> offsets, std::vector<ApLevel> levels,
                                        std::vector<Location> locations, uint32_t num_places,
                                        uint32_t num_aps, std::vector<Location> sample_locations) {
  PlaceDatabase db;
  db.offsets_ = std::move(offsets);
  db.levels_ = std::move(levels);
  db.locations_ = std::move(locations);
  db.sample_locations_ = std::move(sample_locations);
  db.num_places_ = num_places;
  db.num_aps_ = num_aps;
  db.BuildIndex();
  db.BuildFloors();
  return db;
}

void PlaceDatabase::BuildFloors() {
  floor_of_place_.resize(num_places_);
  for (uint32_t p = 0; p < num_places_; ++p) {
    const std::pair<int32_t, int32_t> key{locations_[p].building, locations_[p].floor};
    size_t f = 0;
    // Sites have a handful of floors, and neighbouring places share one: the last is the likely hit.
    if (!floors_.empty() && floors_.back() == key) {
      f = floors_.size() - 1;
    } else {
      while (f < floors_.size() && floors_[f] != key) ++f;
      if (f == floors_.size()) floors_.push_back(key);
    }
    floor_of_place_[p] = static_cast<uint32_t>(f);
  }
  floors_.shrink_to_fit();
  for (const auto& floor : floors_) floor_buildings_.push_back(floor.first);
  std::sort(floor_buildings_.begin(), floor_buildings_.end());
  floor_buildings_.erase(std::unique(floor_buildings_.begin(), floor_buildings_.end()), floor_buildings_.end());
  floor_buildings_.shrink_to_fit();
  building_floor_offsets_.assign(floor_buildings_.size() + 1, 0);
  std::vector<uint32_t> building_of_floor(floors_.size());
  for (size_t f = 0; f < floors_.size(); ++f) {
    building_of_floor[f] = static_cast<uint32_t>(
        std::lower_bound(floor_buildings_.begin(), floor_buildings_.end(), floors_[f].first) - floor_buildings_.begin());
    ++building_floor_offsets_[building_of_floor[f] + 1];
  }
  for (size_t b = 0; b < floor_buildings_.size(); ++b) building_floor_offsets_[b + 1] += building_floor_offsets_[b];
  building_floors_.resize(floors_.size());
  std::vector<uint32_t> next(building_floor_offsets_.begin(), building_floor_offsets_.end() - 1);
  for (size_t f = 0; f < floors_.size(); ++f) building_floors_[next[building_of_floor[f]]++] = static_cast<uint32_t>(f);
}

std::pair<const uint32_t*, const uint32_t*> PlaceDatabase::FloorsOf(int32_t building) const {
  const auto it = std::lower_bound(floor_buildings_.begin(), floor_buildings_.end(), building);
  if (it == floor_buildings_.end() || *it != building) return {nullptr, nullptr};
  const size_t b = static_cast<size_t>(it - floor_buildings_.begin());
  return {building_floors_.data() + building_floor_offsets_[b], building_floors_.data() + building_floor_offsets_[b + 1]};
}

void PlaceDatabase::BuildIndex() {
  ap_offsets_.assign(num_aps_ + 1, 0);
  for (const ApLevel& l : levels_) ++ap_offsets_[l.ap + 1];
  for (uint32_t a = 0; a < num_aps_; ++a) ap_offsets_[a + 1] += ap_offsets_[a];
  posting_entry_.resize(levels_.size());
  posting_level_.resize(levels_.size());
  std::vector<uint32_t> cursor(ap_offsets_.begin(), ap_offsets_.end() - 1);
  for (uint32_t e = 0; e + 1 < offsets_.size(); ++e) {
    for (uint32_t k = offsets_[e]; k < offsets_[e + 1]; ++k) {
      uint32_t slot = cursor[levels_[k].ap]++;
      posting_entry_[slot] = e;
      posting_level_[slot] = levels_[k].level;
    }
  }
  places_end_.resize(num_aps_);
  for (uint32_t a = 0; a < num_aps_; ++a) {
    places_end_[a] = static_cast<uint32_t>(
        std::lower_bound(posting_entry_.begin() + ap_offsets_[a], posting_entry_.begin() + ap_offsets_[a + 1], num_places_) -
        posting_entry_.begin());
  }
}

bool PlaceDatabase::HasFloor(int32_t building, int32_t floor) const {
  return std::find(floors_.begin(), floors_.end(), std::make_pair(building, floor)) != floors_.end();
}

size_t PlaceDatabase::MemoryBytes() const {
  return offsets_.capacity() * sizeof(uint32_t) + levels_.capacity() * sizeof(ApLevel) +
         (locations_.capacity() + sample_locations_.capacity()) * sizeof(Location) + (ap_offsets_.capacity() + places_end_.capacity()) * sizeof(uint32_t) +
         posting_entry_.capacity() * sizeof(uint32_t) + posting_level_.capacity() +
         floors_.capacity() * sizeof(floors_[0]) + floor_of_place_.capacity() * sizeof(uint32_t) +
         floor_buildings_.capacity() * sizeof(int32_t) +
         (building_floor_offsets_.capacity() + building_floors_.capacity()) * sizeof(uint32_t);
}

}  // namespace fabloc
