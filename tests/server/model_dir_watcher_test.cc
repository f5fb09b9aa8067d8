// Tests of ModelDirWatcher on a real directory: the newest good version loads, a corrupt one is
// skipped (and not retried while unchanged), versions another replica stores are picked up, and a
// site whose directory disappears is unloaded.
#include "server/model_dir_watcher.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/testing/server_process.h"
#include "tests/testing/small_model.h"

namespace fabloc::server {
namespace {

namespace fs = std::filesystem;

using testing::SmallModel;

class ModelDirWatcherTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto store = ModelStore::Open(dir_.path());
    ASSERT_TRUE(store.ok());
    store_ = std::move(*store);
  }
  std::string Save(const std::string& site, uint64_t seed) {
    auto version = store_->Save(site, *SmallModel(seed));
    EXPECT_TRUE(version.ok()) << version.status().ToString();
    return version.ok() ? *version : "";
  }

  testing::ScopedTempDir dir_;
  std::unique_ptr<ModelStore> store_;
  SiteRegistry registry_;
};

TEST_F(ModelDirWatcherTest, LoadsTheNewestGoodVersionAndSkipsACorruptOne) {
  Save("campus", 1);
  Save("campus", 2);
  std::ofstream(dir_.path() + "/campus/000003.fabloc", std::ios::binary) << "not a model";
  ModelDirWatcher watcher(store_.get(), &registry_);
  watcher.LoadAll();
  ModelHandle served = registry_.Find("campus");
  ASSERT_NE(served, nullptr);
  EXPECT_EQ(served->version, "000002");
  EXPECT_NE(registry_.Get("campus")->error.find("000003.fabloc"), std::string::npos);

  // A second pass keeps the loaded model (the corrupt file is remembered, not reloaded).
  watcher.SyncOnce();
  EXPECT_EQ(registry_.Find("campus"), served);
}

TEST_F(ModelDirWatcherTest, PicksUpNewVersionsAndUnloadsDeletedSites) {
  Save("campus", 1);
  Save("annex", 1);
  ModelDirWatcher watcher(store_.get(), &registry_);
  watcher.LoadAll();
  EXPECT_EQ(registry_.List().size(), 2u);

  // What another replica sharing the directory does.
  Save("campus", 3);
  ASSERT_TRUE(store_->DeleteSite("annex").ok());
  watcher.SyncOnce();
  ASSERT_NE(registry_.Find("campus"), nullptr);
  EXPECT_EQ(registry_.Find("campus")->version, "000002");
  EXPECT_FALSE(registry_.Get("annex").has_value());
}

TEST_F(ModelDirWatcherTest, ASiteWithOnlyCorruptFilesIsFailedAndOthersStillLoad) {
  Save("good", 1);
  fs::create_directories(dir_.path() + "/bad");
  std::ofstream(dir_.path() + "/bad/000001.fabloc", std::ios::binary) << "garbage";
  ModelDirWatcher watcher(store_.get(), &registry_);
  watcher.LoadAll();
  EXPECT_EQ(registry_.Get("good")->state, SiteState::kServing);
  EXPECT_EQ(registry_.Get("bad")->state, SiteState::kFailed);
  // Fixed by a new good version: it serves on the next pass.
  Save("bad", 4);
  watcher.SyncOnce();
  EXPECT_EQ(registry_.Get("bad")->state, SiteState::kServing);
  EXPECT_EQ(registry_.Find("bad")->version, "000002");
}

TEST_F(ModelDirWatcherTest, LeavesASiteThatTrainsInThisProcessAlone) {
  Save("campus", 1);
  ModelDirWatcher watcher(store_.get(), &registry_);
  watcher.LoadAll();
  ASSERT_TRUE(registry_.BeginTraining("campus").ok());
  Save("campus", 2);  // the training's own save, not yet installed
  watcher.SyncOnce();
  EXPECT_EQ(registry_.Find("campus")->version, "000001");
  registry_.EndTraining("campus", Status::Ok(), false);
}

}  // namespace
}  // namespace fabloc::server
