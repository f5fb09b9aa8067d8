// The walked network and its nearest-point query; see walked_network.h.
#include "core/walked_network.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "core/track_sequences.h"

namespace fabloc {
namespace {

constexpr double kCellM = 4.0;
// A stored step longer than this is not a walk's: the file is corrupt (it would also fill the index).
constexpr double kMaxStoredStepM = 10000.0;

bool SameFloor(const Location& a, const Location& b) { return a.building == b.building && a.floor == b.floor; }

uint64_t CellKey(const Location& floor, int64_t i, int64_t j) {
  uint64_t h = static_cast<uint32_t>(floor.building);
  h = h * 0x9e3779b97f4a7c15ULL + static_cast<uint32_t>(floor.floor);
  h = h * 0x9e3779b97f4a7c15ULL + static_cast<uint64_t>(i);
  h = h * 0x9e3779b97f4a7c15ULL + static_cast<uint64_t>(j);
  return h ^ (h >> 29);
}

int64_t CellOf(double v) { return static_cast<int64_t>(std::floor(v / kCellM)); }

double DistanceToSegment(const Location& p, const Location& a, const Location& b, double* t) {
  const double dx = b.x - a.x, dy = b.y - a.y, l2 = dx * dx + dy * dy;
  *t = l2 > 0.0 ? std::clamp(((p.x - a.x) * dx + (p.y - a.y) * dy) / l2, 0.0, 1.0) : 0.0;
  return std::hypot(p.x - (a.x + *t * dx), p.y - (a.y + *t * dy));
}

// The points of `line` that Douglas-Peucker keeps within kNetworkTolerance, appended to `out`.
void Simplify(const std::vector<Location>& line, std::vector<Location>* out) {
  std::vector<bool> keep(line.size(), false);
  keep.front() = keep.back() = true;
  std::vector<std::pair<size_t, size_t>> spans{{0, line.size() - 1}};
  while (!spans.empty()) {
    const auto [first, last] = spans.back();
    spans.pop_back();
    double worst = kNetworkTolerance;
    size_t at = first;
    for (size_t k = first + 1; k < last; ++k) {
      double t = 0.0;
      const double d = DistanceToSegment(line[k], line[first], line[last], &t);
      if (d > worst) worst = d, at = k;
    }
    if (at == first) continue;
    keep[at] = true;
    spans.push_back({first, at});
    spans.push_back({at, last});
  }
  for (size_t k = 0; k < line.size(); ++k) {
    if (keep[k]) out->push_back(line[k]);
  }
}

}  // namespace

WalkedNetwork WalkedNetwork::FromWalks(const std::vector<LabelledScan>& scans) {
  WalkedNetwork network;
  std::vector<Location> line;
  auto flush = [&] {
    if (line.size() >= 2) {
      network.starts_.push_back(static_cast<uint32_t>(network.points_.size()));
      Simplify(line, &network.points_);
    }
    line.clear();
  };
  for (const std::vector<size_t>& walk : SplitIntoTracks(scans)) {
    for (size_t k = 0; k < walk.size(); ++k) {
      const LabelledScan& s = scans[walk[k]];
      if (k > 0) {
        const LabelledScan& before = scans[walk[k - 1]];
        const bool step = SameFloor(before.location, s.location) &&
                          s.timestamp - before.timestamp <= kMaxNetworkStepSeconds &&
                          std::hypot(s.location.x - before.location.x, s.location.y - before.location.y) <=
                              kMaxNetworkStepM;
        if (!step) flush();
      }
      line.push_back(s.location);
    }
    flush();
  }
  // At their exact sizes, as a model read from its file holds them.
  network.points_.shrink_to_fit();
  network.starts_.shrink_to_fit();
  network.BuildIndex();
  return network;
}

StatusOr<WalkedNetwork> WalkedNetwork::FromPolylines(std::vector<Location> points, std::vector<uint32_t> starts) {
  for (size_t k = 0; k < starts.size(); ++k) {
    const uint64_t end = k + 1 < starts.size() ? starts[k + 1] : points.size();
    if (end > points.size() || starts[k] >= end || end - starts[k] < 2 || (k == 0 && starts[k] != 0)) {
      return Status::InvalidArgument("walked network: polyline " + std::to_string(k) +
                                     " does not start after the one before with at least two points");
    }
    for (uint64_t j = starts[k]; j < end; ++j) {
      const Location& p = points[j];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !SameFloor(p, points[starts[k]])) {
        return Status::InvalidArgument("walked network: point " + std::to_string(j) +
                                       " is not finite or leaves its polyline's building and floor");
      }
      if (j > starts[k] && std::hypot(p.x - points[j - 1].x, p.y - points[j - 1].y) > kMaxStoredStepM) {
        return Status::InvalidArgument("walked network: the step to point " + std::to_string(j) + " is longer than " +
                                       std::to_string(static_cast<int>(kMaxStoredStepM)) + " m");
      }
    }
  }
  if (starts.empty() && !points.empty()) return Status::InvalidArgument("walked network: points without a polyline");
  WalkedNetwork network;
  network.points_ = std::move(points);
  network.starts_ = std::move(starts);
  network.BuildIndex();
  return network;
}

void WalkedNetwork::BuildIndex() {
  cells_.clear();
  for (size_t k = 0; k < starts_.size(); ++k) {
    const size_t end = k + 1 < starts_.size() ? starts_[k + 1] : points_.size();
    for (size_t j = starts_[k]; j + 1 < end; ++j) {
      // The cells of points every half cell along the step: linear in its length.
      const Location& a = points_[j];
      const Location& b = points_[j + 1];
      const int samples = 1 + static_cast<int>(std::ceil(2.0 * std::hypot(b.x - a.x, b.y - a.y) / kCellM));
      uint64_t last = 0;
      for (int s = 0; s <= samples; ++s) {
        const double t = static_cast<double>(s) / samples;
        const uint64_t key = CellKey(a, CellOf(a.x + t * (b.x - a.x)), CellOf(a.y + t * (b.y - a.y)));
        if (s > 0 && key == last) continue;
        std::vector<uint32_t>& cell = cells_[key];
        if (cell.empty() || cell.back() != j) cell.push_back(static_cast<uint32_t>(j));
        last = key;
      }
    }
  }
}

size_t WalkedNetwork::MemoryBytes() const {
  size_t bytes = points_.capacity() * sizeof(Location) + starts_.capacity() * sizeof(uint32_t);
  for (const auto& [key, cell] : cells_) bytes += sizeof(key) + cell.capacity() * sizeof(uint32_t) + 32;
  return bytes;
}

bool WalkedNetwork::Nearest(const Location& at, double gate_m, Location* out) const {
  if (cells_.empty() || !std::isfinite(at.x) || !std::isfinite(at.y) || !(gate_m > 0.0) ||
      !(gate_m < kMaxStoredStepM)) {
    return false;
  }
  // Every point of a step is within a quarter cell of a point whose cell holds it: one cell more.
  const int64_t reach = static_cast<int64_t>(std::ceil(gate_m / kCellM)) + 1;
  const int64_t ci = CellOf(at.x), cj = CellOf(at.y);
  double best = gate_m;
  bool found = false;
  for (int64_t i = ci - reach; i <= ci + reach; ++i) {
    for (int64_t j = cj - reach; j <= cj + reach; ++j) {
      const auto it = cells_.find(CellKey(at, i, j));
      if (it == cells_.end()) continue;
      for (uint32_t step : it->second) {
        const Location& a = points_[step];
        const Location& b = points_[step + 1];
        if (!SameFloor(a, at)) continue;
        double t = 0.0;
        const double d = DistanceToSegment(at, a, b, &t);
        // Cells and steps are visited in an order fixed by the stored network: replicas agree on ties.
        if (d < best) {
          best = d;
          found = true;
          *out = Location{at.building, at.floor, a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)};
        }
      }
    }
  }
  return found;
}

}  // namespace fabloc
