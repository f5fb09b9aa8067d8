// A tiny synthetic site for the fuzz targets: a few places on two floors heard by a handful of
// access points, trained with fixed detector parameters in well under a second.
#pragma once

#include <cstdlib>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "core/site_model.h"

namespace fabloc::fuzz {

// 6 positions x 8 scans; access point WAP00j is strongest near position j.
inline std::vector<LabelledScan> TinySiteScans() {
  std::vector<LabelledScan> scans;
  uint32_t state = 12345;
  auto noise = [&state] {
    state = state * 1103515245u + 12345u;
    return static_cast<double>((state >> 16) % 7) - 3.0;
  };
  for (int position = 0; position < 6; ++position) {
    for (int s = 0; s < 8; ++s) {
      LabelledScan scan;
      scan.location = Location{0, position / 3, 10.0 * position, 5.0 * (position % 3)};
      scan.user_id = s % 2;
      scan.phone_id = 1;
      for (int ap = 0; ap < 8; ++ap) {
        const int distance = std::abs(ap - position);
        if (distance > 3) continue;
        scan.readings.push_back({"WAP00" + std::to_string(ap), -45.0 - 12.0 * distance + noise()});
      }
      scans.push_back(std::move(scan));
    }
  }
  return scans;
}

// Trains the tiny site; aborts (this is test scaffolding) when training fails.
inline std::shared_ptr<const SiteModel> TrainTinySite() {
  TrainOptions options;
  options.detector = DetectorParams{0.3135, 0.0004};
  options.threads = 1;
  auto model = SiteModel::Train(TinySiteScans(), options);
  if (!model.ok()) {
    std::fprintf(stderr, "tiny site training failed: %s\n", model.status().ToString().c_str());
    std::abort();
  }
  return *model;
}

}  // namespace fabloc::fuzz
