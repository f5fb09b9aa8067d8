// Every way a save can fail, injected with FaultEnv on a real directory: a write error, running
// out of space half-way, the file's fsync, its close, the link that claims the version, and the
// directory's fsync. Each must give a clear error naming the step, keep the previous version
// serving, and leave nothing on disk that a restart would load (no version file, no temporary).
#include <algorithm>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "server/error_reason.h"
#include "server/model_dir_watcher.h"
#include "server/model_store.h"
#include "server/training_lease.h"
#include "tests/testing/fault_env.h"
#include "tests/testing/server_process.h"
#include "tests/testing/small_model.h"

namespace fabloc::server {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::Fault;
using testing::SmallModel;

struct FaultCase {
  Fault fault;
  const char* step;  // what the error must name
};

class ModelStoreFaultTest : public ::testing::TestWithParam<FaultCase> {
 protected:
  void SetUp() override {
    auto store = ModelStore::Open(dir_.path(), &env_);
    ASSERT_TRUE(store.ok());
    store_ = std::move(*store);
  }
  std::vector<std::string> SiteFiles(const std::string& site) const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_.path() + "/" + site)) {
      names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }

  testing::ScopedTempDir dir_;
  testing::FaultEnv env_;
  std::unique_ptr<ModelStore> store_;
  SiteRegistry registry_;
};

TEST_P(ModelStoreFaultTest, AFailedSaveKeepsThePreviousVersionServingAndLeavesNothingBehind) {
  TrainingLeases leases(&registry_, store_.get(), 1, 0);
  auto commit = [&](uint64_t seed) {
    auto lease = leases.Admit("campus", false);
    EXPECT_TRUE(lease.ok());
    EXPECT_TRUE((*lease)->AwaitSlot(TrainingLeases::Clock::time_point::max()).ok());
    return (*lease)->Commit(SmallModel(seed));
  };
  ASSERT_TRUE(commit(1).ok());
  ASSERT_EQ(registry_.Find("campus")->version, "000001");

  env_.FailNext(GetParam().fault);
  auto failed = commit(2);
  ASSERT_FALSE(failed.ok()) << "the injected fault went unnoticed";
  EXPECT_THAT(failed.status().message(), HasSubstr(GetParam().step));
  EXPECT_THAT(failed.status().message(), HasSubstr("saving site 'campus'"));
  EXPECT_EQ(failed.status().reason(), reason::kStorageFailed);
  if (GetParam().fault == Fault::kNoSpace) {
    EXPECT_THAT(failed.status().message(), HasSubstr("No space left on device"));
  }

  // The previous version serves, the site shows the error, and the directory holds only it.
  auto snap = registry_.Get("campus");
  ASSERT_TRUE(snap);
  EXPECT_EQ(snap->served->version, "000001");
  EXPECT_FALSE(snap->retraining);
  EXPECT_THAT(snap->error, HasSubstr(GetParam().step));
  EXPECT_EQ(SiteFiles("campus"), std::vector<std::string>{"000001.fabloc"});

  // A restart loads the previous version.
  SiteRegistry restarted;
  auto reopened = ModelStore::Open(dir_.path());
  ASSERT_TRUE(reopened.ok());
  ModelDirWatcher watcher(reopened->get(), &restarted);
  watcher.LoadAll();
  ASSERT_NE(restarted.Find("campus"), nullptr);
  EXPECT_EQ(restarted.Find("campus")->version, "000001");
  EXPECT_TRUE(restarted.Get("campus")->error.empty());

  // Once the fault is gone, the next save succeeds.
  auto next = commit(3);
  ASSERT_TRUE(next.ok()) << next.status().ToString();
  EXPECT_EQ(registry_.Find("campus")->version, *next);
}

INSTANTIATE_TEST_SUITE_P(
    EveryStep, ModelStoreFaultTest,
    ::testing::Values(FaultCase{Fault::kCreate, "create "}, FaultCase{Fault::kWrite, "write "},
                      FaultCase{Fault::kNoSpace, "write "}, FaultCase{Fault::kSync, "fsync "},
                      FaultCase{Fault::kClose, "close "}, FaultCase{Fault::kLink, "link "},
                      FaultCase{Fault::kSyncDir, "fsync directory "}),
    [](const ::testing::TestParamInfo<FaultCase>& info) {
      switch (info.param.fault) {
        case Fault::kCreate: return std::string("Create");
        case Fault::kWrite: return std::string("Write");
        case Fault::kNoSpace: return std::string("NoSpace");
        case Fault::kSync: return std::string("Fsync");
        case Fault::kClose: return std::string("Close");
        case Fault::kLink: return std::string("Link");
        case Fault::kSyncDir: return std::string("DirectoryFsync");
      }
      return std::string("Unknown");
    });

// The age rule of RemoveLeftovers, on FaultEnv's clock: a fresh temporary file of another host is
// its save in flight and kept; the same file an hour later is a leftover.
TEST(ModelStoreLeftoversTest, AnotherHostsTemporaryFileIsRemovedOnlyOnceItIsOld) {
  testing::ScopedTempDir dir;
  testing::FaultEnv env;
  auto store = ModelStore::Open(dir.path(), &env);
  ASSERT_TRUE(store.ok());
  ASSERT_TRUE((*store)->Save("campus", *SmallModel(1)).ok());
  const std::string in_flight = dir.path() + "/campus/.tmp-42-1-0@another-host.fabloc";
  std::ofstream(in_flight) << "half a model";
  EXPECT_TRUE((*store)->RemoveLeftovers().empty());
  EXPECT_TRUE(fs::exists(in_flight));
  env.AdvanceClock(std::chrono::hours(1));
  EXPECT_EQ((*store)->RemoveLeftovers(), std::vector<std::string>{in_flight});
  EXPECT_FALSE(fs::exists(in_flight));
  EXPECT_TRUE(fs::exists(dir.path() + "/campus/000001.fabloc")) << "a version file was removed";
}

}  // namespace
}  // namespace fabloc::server
