// Tests of ModelStore on a real temporary directory: versions count up and list newest first, saved
// files load back byte for byte, odd entries are ignored, and deletion is complete.
#include "server/model_store.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/testing/server_process.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc::server {
namespace {

namespace fs = std::filesystem;

std::shared_ptr<const SiteModel> SmallModel() {
  testing::SyntheticSiteOptions o;
  o.buildings = 1;
  TrainOptions options;
  options.detector = DetectorParams{};
  options.threads = 1;
  options.trained_at_unix_ms = 1700000000000;
  auto model = SiteModel::Train(testing::MakeSyntheticSite(o), options);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  return *model;
}

std::unique_ptr<ModelStore> OpenStore(const std::string& dir) {
  auto store = ModelStore::Open(dir);
  EXPECT_TRUE(store.ok()) << store.status().ToString();
  return store.ok() ? std::move(*store) : nullptr;
}

TEST(ModelStoreTest, OpenCreatesTheDirectory) {
  testing::ScopedTempDir tmp;
  const std::string dir = tmp.path() + "/nested/models";
  auto store = ModelStore::Open(dir);
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  EXPECT_TRUE(fs::is_directory(dir));
  EXPECT_EQ(ModelStore::Open("").status().code(), StatusCode::kInvalidArgument);
}

TEST(ModelStoreTest, SavesIncreasingVersionsThatLoadBack) {
  testing::ScopedTempDir tmp;
  auto store = OpenStore(tmp.path());
  ASSERT_NE(store, nullptr);
  auto model = SmallModel();
  auto v1 = store->Save("campus-a", *model);
  auto v2 = store->Save("campus-a", *model);
  ASSERT_TRUE(v1.ok()) << v1.status().ToString();
  ASSERT_TRUE(v2.ok()) << v2.status().ToString();
  EXPECT_EQ(*v1, "000001");
  EXPECT_EQ(*v2, "000002");

  std::vector<StoredVersion> versions = store->ListVersions("campus-a");
  ASSERT_EQ(versions.size(), 2u);
  EXPECT_EQ(versions[0].version, "000002");
  EXPECT_EQ(versions[1].version, "000001");
  EXPECT_EQ(versions[0].path, tmp.path() + "/campus-a/000002.fabloc");

  auto loaded = LoadModelFile(versions[0].path);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  EXPECT_EQ((*loaded)->Serialize(), model->Serialize());
  // No temporary file is left beside the versions.
  int entries = 0;
  for (const auto& e : fs::directory_iterator(tmp.path() + "/campus-a")) entries += e.exists();
  EXPECT_EQ(entries, 2);
}

TEST(ModelStoreTest, ListsOnlyValidSiteDirectoriesAndVersionFiles) {
  testing::ScopedTempDir tmp;
  auto store = OpenStore(tmp.path());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->Save("beta", *SmallModel()).ok());
  fs::create_directories(tmp.path() + "/alpha");
  fs::create_directories(tmp.path() + "/.deleted-gamma-1");
  fs::create_directories(tmp.path() + "/Bad.Name");
  std::ofstream(tmp.path() + "/stray-file").put('x');
  std::ofstream(tmp.path() + "/beta/notes.txt").put('x');
  std::ofstream(tmp.path() + "/beta/.tmp-1.fabloc").put('x');
  std::ofstream(tmp.path() + "/beta/000000.fabloc").put('x');

  auto sites = store->ListSites();
  ASSERT_TRUE(sites.ok());
  EXPECT_EQ(*sites, (std::vector<std::string>{"alpha", "beta"}));
  std::vector<StoredVersion> versions = store->ListVersions("beta");
  ASSERT_EQ(versions.size(), 1u);
  EXPECT_EQ(versions[0].number, 1u);
  EXPECT_TRUE(store->ListVersions("alpha").empty());
  EXPECT_TRUE(store->ListVersions("missing").empty());
}

TEST(ModelStoreTest, RefusesSiteNamesThatCouldEscapeTheDirectory) {
  testing::ScopedTempDir tmp;
  auto store = OpenStore(tmp.path());
  ASSERT_NE(store, nullptr);
  auto model = SmallModel();
  for (const std::string bad : {"../escape", "a/b", ".hidden", ""}) {
    EXPECT_EQ(store->Save(bad, *model).status().code(), StatusCode::kInvalidArgument) << bad;
  }
  EXPECT_FALSE(fs::exists(tmp.path() + "/../escape"));
}

TEST(ModelStoreTest, DeleteRemovesEveryVersion) {
  testing::ScopedTempDir tmp;
  auto store = OpenStore(tmp.path());
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->Save("campus", *SmallModel()).ok());
  EXPECT_TRUE(store->HasSite("campus"));
  ASSERT_TRUE(store->DeleteSite("campus").ok());
  EXPECT_FALSE(store->HasSite("campus"));
  EXPECT_TRUE(fs::is_empty(tmp.path()));
  EXPECT_EQ(store->DeleteSite("campus").code(), StatusCode::kNotFound);
  // Versions start again from 1 for a site trained anew.
  EXPECT_EQ(*store->Save("campus", *SmallModel()), "000001");
}

}  // namespace
}  // namespace fabloc::server
