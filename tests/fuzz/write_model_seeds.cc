// Writes the small seed models of the fuzz_model_file corpus (tests/fuzz/corpus/fuzz_model_file/):
//   write_model_seeds DIR
// Each is a real model of the current format version (every section: options, accuracy
// calibration, vocabulary, tree, places, sample positions, tracking parameters), as small as a site
// can be (three or four access points, a few bins, a few places), because libFuzzer's cost per
// input grows with its size: a seed of 1 KB is mutated, checksummed and parsed several times faster
// than one of 8 KB, and covers the same code. Training is seeded and time-stamped, so the files
// reproduce byte for byte.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/site_model.h"

namespace {

// `aps` access points heard along a corridor of `positions` places on two floors, `scans` scans
// each, by two users; the BSSIDs are `names`.
std::vector<fabloc::LabelledScan> Corridor(const std::vector<std::string>& names, int positions, int scans) {
  std::vector<fabloc::LabelledScan> out;
  uint32_t state = 7;
  auto noise = [&state] {
    state = state * 1103515245u + 12345u;
    return static_cast<double>((state >> 16) % 5) - 2.0;
  };
  for (int p = 0; p < positions; ++p) {
    for (int s = 0; s < scans; ++s) {
      fabloc::LabelledScan scan;
      scan.location = fabloc::Location{0, p % 2, 8.0 * p, 3.0 * s};
      scan.user_id = s % 2;
      scan.phone_id = 1;
      scan.timestamp = 1000 * (p * scans + s);
      for (size_t ap = 0; ap < names.size(); ++ap) {
        const int distance = std::abs(static_cast<int>(ap) - p);
        if (distance > 1) continue;
        scan.readings.push_back({names[ap], -50.0 - 15.0 * distance + noise()});
      }
      out.push_back(std::move(scan));
    }
  }
  return out;
}

bool Write(const std::string& path, const std::vector<fabloc::LabelledScan>& scans, int bins) {
  fabloc::TrainOptions options;
  options.bins.width_dbm = 100.0 / bins;
  options.bins.lower_dbm = -100.0;
  options.bins.count = bins;
  options.detector = fabloc::DetectorParams{0.3135, 0.0004};
  options.threads = 1;
  options.trained_at_unix_ms = 1700000000000;
  auto model = fabloc::SiteModel::Train(scans, options);
  if (!model.ok()) {
    std::fprintf(stderr, "%s: %s\n", path.c_str(), model.status().ToString().c_str());
    return false;
  }
  if (fabloc::Status s = fabloc::SaveModelFile(**model, path); !s.ok()) {
    std::fprintf(stderr, "%s\n", s.ToString().c_str());
    return false;
  }
  std::printf("%s: %zu bytes, %u places, %u features\n", path.c_str(), (*model)->Serialize().size(),
              (*model)->info().places, (*model)->info().features);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  // Plain names, and MAC-48 names in mixed spellings (normalised when the file loads).
  const bool ok = Write(dir + "/small-v4.fabloc", Corridor({"WAP000", "WAP001", "WAP002"}, 3, 3), 3) &&
                  Write(dir + "/small-mac-v4.fabloc",
                        Corridor({"AA:BB:CC:00:00:01", "aa-bb-cc-00-00-02", "aabbcc000003", "WAP004"}, 4, 2), 4);
  return ok ? 0 : 1;
}
