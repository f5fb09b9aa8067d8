// The places of each building and of each floor, in increasing order: the default answer's steps
// weigh only the places of one building, then of one floor, so the places the engine did not touch
// are reached through these lists, whose length does not grow with the rest of the site
// (answer.cc, SparseUnlisted).
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "core/place_database.h"

namespace fabloc {

class PlacesByArea {
 public:
  PlacesByArea() = default;
  explicit PlacesByArea(const PlaceDatabase& places);

  // The places of floor index `floor` (PlaceDatabase::floors), increasing: [first, last).
  std::pair<const uint32_t*, const uint32_t*> OfFloor(uint32_t floor) const;
  // The places of `building`, increasing (empty when it has none).
  std::pair<const uint32_t*, const uint32_t*> OfBuilding(int32_t building) const;

  size_t MemoryBytes() const;

 private:
  std::vector<uint32_t> floor_offsets_{0};  // floor f: floor_places_[floor_offsets_[f] ..]
  std::vector<uint32_t> floor_places_;
  std::vector<int32_t> buildings_;  // building ids, increasing; building i: building_places_[...]
  std::vector<uint32_t> building_offsets_{0};
  std::vector<uint32_t> building_places_;
};

}  // namespace fabloc
