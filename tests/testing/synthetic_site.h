// A synthetic WiFi site for tests: access points on a plane over buildings and floors, scans with
// log-distance path loss and noise. Deterministic for a seed, so tests can rely on its shape.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "core/scan.h"

namespace fabloc::testing {

struct SyntheticSiteOptions {
  int buildings = 2;
  int floors = 2;
  int aps_per_floor = 6;
  int locations_per_floor = 8;
  int scans_per_location = 4;
  int users = 3;
  double noise_db = 3.0;  // standard deviation of each RSSI reading
  uint64_t seed = 1;
};

inline std::vector<LabelledScan> MakeSyntheticSite(const SyntheticSiteOptions& o) {
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> pos(0.0, 60.0);
  std::normal_distribution<double> noise(0.0, o.noise_db);
  struct Ap { std::string bssid; int building, floor; double x, y; };
  std::vector<Ap> aps;
  for (int b = 0; b < o.buildings; ++b)
    for (int f = 0; f < o.floors; ++f)
      for (int a = 0; a < o.aps_per_floor; ++a)
        aps.push_back({"ap-" + std::to_string(b) + "-" + std::to_string(f) + "-" + std::to_string(a), b, f,
                       pos(rng) + 200.0 * b, pos(rng)});
  std::vector<LabelledScan> scans;
  for (int b = 0; b < o.buildings; ++b) {
    for (int f = 0; f < o.floors; ++f) {
      for (int l = 0; l < o.locations_per_floor; ++l) {
        const double x = pos(rng) + 200.0 * b, y = pos(rng);
        for (int s = 0; s < o.scans_per_location; ++s) {
          LabelledScan scan;
          scan.location = Location{b, f, x, y};
          scan.user_id = static_cast<int32_t>((l + s) % o.users);
          scan.phone_id = scan.user_id;
          for (const Ap& ap : aps) {
            if (ap.building != b) continue;
            const double d = std::hypot(ap.x - x, ap.y - y) + 1.0;
            const double rssi = -35.0 - 25.0 * std::log10(d) - 12.0 * std::abs(ap.floor - f) + noise(rng);
            if (rssi > -100.0) scan.readings.push_back({ap.bssid, std::round(rssi)});
          }
          scans.push_back(std::move(scan));
        }
      }
    }
  }
  return scans;
}

}  // namespace fabloc::testing
