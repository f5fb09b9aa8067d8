// A small trained model (one synthetic building, fixed detector) for tests that need a real
// SiteModel to store, load or swap but do not care what it answers.
#pragma once

#include <cstdint>
#include <memory>

#include <gtest/gtest.h>

#include "core/site_model.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc::testing {

inline std::shared_ptr<const SiteModel> SmallModel(uint64_t seed) {
  SyntheticSiteOptions site;
  site.buildings = 1;
  site.seed = seed;
  TrainOptions options;
  options.detector = DetectorParams{};
  options.threads = 1;
  auto model = SiteModel::Train(MakeSyntheticSite(site), options);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  return model.ok() ? *model : nullptr;
}

}  // namespace fabloc::testing
