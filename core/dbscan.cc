// DBSCAN over scan positions with a uniform grid; see dbscan.h.
//
// Each point falls into a cell of side eps keyed by (building, floor, cell x, cell y); a region
// query looks at the 3 x 3 cells around the point, so points of other buildings or floors are
// never examined. Cluster ids are renumbered at the end so they follow each cluster's first point.
#include "core/dbscan.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <unordered_map>

namespace fabloc {
namespace {

constexpr int kUnvisited = -2;
constexpr int kNoise = -1;

struct CellKey {
  int32_t building;
  int32_t floor;
  int64_t cx;
  int64_t cy;
  bool operator==(const CellKey& o) const {
    return building == o.building && floor == o.floor && cx == o.cx && cy == o.cy;
  }
};

struct CellKeyHash {
  size_t operator()(const CellKey& k) const {
    uint64_t h = static_cast<uint32_t>(k.building) * 0x9E3779B97F4A7C15ull;
    h ^= (static_cast<uint32_t>(k.floor) + 0x632BE59BD9B4E019ull) + (h << 6) + (h >> 2);
    h ^= (static_cast<uint64_t>(k.cx) * 0xC2B2AE3D27D4EB4Full) + (h << 6) + (h >> 2);
    h ^= (static_cast<uint64_t>(k.cy) * 0x165667B19E3779F9ull) + (h << 6) + (h >> 2);
    return static_cast<size_t>(h ^ (h >> 29));
  }
};

// Non-finite coordinates share one sentinel cell; they are never within eps of anything.
constexpr int64_t kNonFiniteCell = std::numeric_limits<int64_t>::min();
constexpr double kMaxCell = 4.0e18;

int64_t CellOf(double v, double eps) {
  if (!std::isfinite(v)) return kNonFiniteCell;
  double c = eps > 0.0 ? std::floor(v / eps) : v;
  if (!(c > -kMaxCell)) c = -kMaxCell;  // also catches v / eps overflowing to -inf
  if (!(c < kMaxCell)) c = kMaxCell;
  return static_cast<int64_t>(c);
}

class Grid {
 public:
  Grid(const std::vector<Location>& points, double eps) : points_(points), eps_(eps), eps2_(eps * eps) {
    cells_.reserve(points.size());
    for (size_t i = 0; i < points.size(); ++i) cells_[KeyOf(points[i], 0, 0)].push_back(static_cast<uint32_t>(i));
  }

  // The indices of the points within eps of point i, i itself included.
  void Neighbours(size_t i, std::vector<uint32_t>* out) const {
    out->clear();
    const Location& p = points_[i];
    // With eps == 0 cells hold exactly equal positions, so only the point's own cell matters.
    int span = (eps_ > 0.0 && std::isfinite(p.x) && std::isfinite(p.y)) ? 1 : 0;
    for (int dx = -span; dx <= span; ++dx) {
      for (int dy = -span; dy <= span; ++dy) {
        auto it = cells_.find(KeyOf(p, dx, dy));
        if (it == cells_.end()) continue;
        for (uint32_t j : it->second) {
          const Location& q = points_[j];
          double ddx = q.x - p.x;
          double ddy = q.y - p.y;
          if (j == i || ddx * ddx + ddy * ddy <= eps2_) out->push_back(j);
        }
      }
    }
  }

 private:
  CellKey KeyOf(const Location& p, int dx, int dy) const {
    int64_t cx = CellOf(p.x, eps_);
    int64_t cy = CellOf(p.y, eps_);
    if (cx != kNonFiniteCell) cx += dx;
    if (cy != kNonFiniteCell) cy += dy;
    return CellKey{p.building, p.floor, cx, cy};
  }

  const std::vector<Location>& points_;
  double eps_;
  double eps2_;
  std::unordered_map<CellKey, std::vector<uint32_t>, CellKeyHash> cells_;
};

}  // namespace

std::vector<int> ClusterLocations(const std::vector<Location>& locations, const DbscanOptions& options) {
  double eps = std::isfinite(options.eps_m) && options.eps_m > 0.0 ? options.eps_m : 0.0;
  if (options.eps_m == std::numeric_limits<double>::infinity()) eps = std::numeric_limits<double>::max();
  size_t min_pts = static_cast<size_t>(std::max(options.min_pts, 1));
  Grid grid(locations, eps);

  std::vector<int> labels(locations.size(), kUnvisited);
  std::vector<uint32_t> neighbours;
  std::deque<uint32_t> frontier;
  int next_cluster = 0;
  for (size_t i = 0; i < locations.size(); ++i) {
    if (labels[i] != kUnvisited) continue;
    grid.Neighbours(i, &neighbours);
    if (neighbours.size() < min_pts) {
      labels[i] = kNoise;
      continue;
    }
    int cluster = next_cluster++;
    labels[i] = cluster;
    frontier.assign(neighbours.begin(), neighbours.end());
    while (!frontier.empty()) {
      uint32_t q = frontier.front();
      frontier.pop_front();
      if (labels[q] == kNoise) labels[q] = cluster;  // a border point: known not to be core
      if (labels[q] != kUnvisited) continue;
      labels[q] = cluster;
      grid.Neighbours(q, &neighbours);
      if (neighbours.size() < min_pts) continue;
      for (uint32_t r : neighbours) {
        if (labels[r] == kUnvisited || labels[r] == kNoise) frontier.push_back(r);
      }
    }
  }

  std::vector<int> renumber(static_cast<size_t>(next_cluster), -1);
  int next_id = 0;
  for (int& label : labels) {
    if (label < 0) continue;
    if (renumber[static_cast<size_t>(label)] < 0) renumber[static_cast<size_t>(label)] = next_id++;
    label = renumber[static_cast<size_t>(label)];
  }
  return labels;
}

}  // namespace fabloc
