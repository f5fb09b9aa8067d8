// The places of each building and floor; see places_by_area.h.
#include "core/places_by_area.h"

#include <algorithm>

namespace fabloc {

PlacesByArea::PlacesByArea(const PlaceDatabase& places) {
  const uint32_t n = places.num_places();
  const std::vector<std::pair<int32_t, int32_t>>& floors = places.floors();
  const uint32_t* floor_of_place = places.floor_of_place();
  floor_offsets_.assign(floors.size() + 1, 0);
  for (uint32_t p = 0; p < n; ++p) ++floor_offsets_[floor_of_place[p] + 1];
  for (size_t f = 0; f < floors.size(); ++f) floor_offsets_[f + 1] += floor_offsets_[f];
  floor_places_.resize(n);
  std::vector<uint32_t> next(floor_offsets_.begin(), floor_offsets_.end() - 1);
  for (uint32_t p = 0; p < n; ++p) floor_places_[next[floor_of_place[p]]++] = p;

  buildings_ = places.buildings();
  building_offsets_.assign(buildings_.size() + 1, 0);
  std::vector<uint32_t> building_of_floor(floors.size());
  for (size_t b = 0; b < buildings_.size(); ++b) {
    const auto [first, last] = places.FloorsOf(buildings_[b]);
    for (const uint32_t* f = first; f != last; ++f) building_of_floor[*f] = static_cast<uint32_t>(b);
  }
  for (uint32_t p = 0; p < n; ++p) ++building_offsets_[building_of_floor[floor_of_place[p]] + 1];
  for (size_t b = 0; b < buildings_.size(); ++b) building_offsets_[b + 1] += building_offsets_[b];
  building_places_.resize(n);
  next.assign(building_offsets_.begin(), building_offsets_.end() - 1);
  for (uint32_t p = 0; p < n; ++p) building_places_[next[building_of_floor[floor_of_place[p]]]++] = p;
}

std::pair<const uint32_t*, const uint32_t*> PlacesByArea::OfFloor(uint32_t floor) const {
  if (floor + 1 >= floor_offsets_.size()) return {nullptr, nullptr};
  return {floor_places_.data() + floor_offsets_[floor], floor_places_.data() + floor_offsets_[floor + 1]};
}

std::pair<const uint32_t*, const uint32_t*> PlacesByArea::OfBuilding(int32_t building) const {
  const auto it = std::lower_bound(buildings_.begin(), buildings_.end(), building);
  if (it == buildings_.end() || *it != building) return {nullptr, nullptr};
  const size_t b = static_cast<size_t>(it - buildings_.begin());
  return {building_places_.data() + building_offsets_[b], building_places_.data() + building_offsets_[b + 1]};
}

size_t PlacesByArea::MemoryBytes() const {
  return (floor_offsets_.capacity() + floor_places_.capacity() + building_offsets_.capacity() +
          building_places_.capacity()) * sizeof(uint32_t) + buildings_.capacity() * sizeof(int32_t);
}

}  // namespace fabloc
