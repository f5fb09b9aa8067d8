// The two check-then-act races of the site lifecycle, forced deterministically and shown safe.
//
// Each test stops one operation at the exact point where the other used to slip in (a hook of
// LocalizerService or ModelDirWatcher), runs the other there, and checks that disk and registry
// agree afterwards:
//   - delete against train: a Train arriving while a delete removes the files is refused
//     (SITE_DELETING), and a delete arriving while a training commits is refused (SITE_TRAINING);
//   - watcher against train: a version the watcher loaded before a training installed a newer one
//     is not put back over it, and one it loaded before a delete does not bring the site back.
// The service, registry, store, leases and pools are the real ones, on a real directory.
#include <future>
#include <string_view>

#include <gtest/gtest.h>

#include "server/auth.h"
#include "server/dispatcher.h"
#include "server/error_reason.h"
#include "server/localizer_service.h"
#include "server/metrics.h"
#include "server/model_dir_watcher.h"
#include "tests/testing/server_process.h"
#include "tests/testing/small_model.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc::server {
namespace {

using testing::MakeSyntheticSite;
using testing::SmallModel;
using testing::SyntheticSiteOptions;

class LifecycleRaceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto store = ModelStore::Open(dir_.path());
    ASSERT_TRUE(store.ok());
    store_ = std::move(*store);
    leases_ = std::make_unique<TrainingLeases>(&registry_, store_.get(), 1, 1);
    ServiceCore core;
    core.registry = &registry_;
    core.store = store_.get();
    core.localize_pool = &localize_pool_;
    core.train_pool = &train_pool_;
    core.trainings = leases_.get();
    core.auth = auth_.get();
    core.metrics = &metrics_;
    core.stage_hook = [this](std::string_view stage, const std::string& site) {
      if (stage_hook_) stage_hook_(stage, site);
    };
    service_ = std::make_unique<LocalizerService>(core);
  }

  // Starts a training of `site` on a small synthetic site; the future holds its answer.
  std::future<Status> StartTrain(const std::string& site, uint64_t seed) {
    auto promise = std::make_shared<std::promise<Status>>();
    std::future<Status> answer = promise->get_future();
    RequestContext ctx;
    auto grant = service_->AuthorizeTrain(ctx, site);
    if (!grant.ok()) {
      promise->set_value(grant.status());
      return answer;
    }
    TrainingInput input;
    v1::TrainOptions options;
    options.set_pzge(0.3135);
    options.set_pzgne(0.0004);
    options.set_seed(seed);
    EXPECT_TRUE(input.SetHeader(site, options).ok());
    SyntheticSiteOptions synthetic;
    synthetic.buildings = 1;
    synthetic.seed = seed;
    EXPECT_TRUE(input.AddScans(MakeSyntheticSite(synthetic)).ok());
    service_->Train(ctx, *grant, std::move(input), &response_,
                    [promise](const Status& s) { promise->set_value(s); });
    return answer;
  }

  Status Delete(const std::string& site) {
    v1::DeleteSiteRequest request;
    request.set_site(site);
    v1::DeleteSiteResponse response;
    return service_->DeleteSite(RequestContext(), request, &response);
  }

  testing::ScopedTempDir dir_;
  std::unique_ptr<ModelStore> store_;
  SiteRegistry registry_;
  std::unique_ptr<Authenticator> auth_ = Authenticator::Disabled();
  Metrics metrics_;
  std::unique_ptr<TrainingLeases> leases_;
  // Destroyed (joined) before the leases their tasks use.
  Dispatcher localize_pool_{Dispatcher::Options{"localize", 1, 4}};
  Dispatcher train_pool_{Dispatcher::Options{"train", 2, 2}};
  std::function<void(std::string_view, const std::string&)> stage_hook_;
  std::unique_ptr<LocalizerService> service_;
  v1::TrainResponse response_;
};

TEST_F(LifecycleRaceTest, ATrainArrivingWhileADeleteRemovesTheFilesIsRefused) {
  ASSERT_TRUE(store_->Save("campus", *SmallModel(1)).ok());
  registry_.Install("campus", SmallModel(1), "000001");

  std::future<Status> train;
  stage_hook_ = [&](std::string_view stage, const std::string& site) {
    if (stage == "delete:begun") train = StartTrain(site, 2);  // the old code admitted it here
  };
  Status deleted = Delete("campus");
  stage_hook_ = nullptr;
  ASSERT_TRUE(deleted.ok()) << deleted.ToString();
  ASSERT_TRUE(train.valid());
  Status trained = train.get();
  EXPECT_EQ(trained.code(), StatusCode::kFailedPrecondition) << trained.ToString();
  EXPECT_EQ(trained.reason(), reason::kSiteDeleting);
  // Disk and registry agree: the site is gone from both.
  EXPECT_FALSE(registry_.Get("campus").has_value());
  EXPECT_FALSE(store_->HasSite("campus"));
  // And it can be trained again afterwards.
  EXPECT_TRUE(StartTrain("campus", 3).get().ok());
  EXPECT_EQ(registry_.Find("campus")->version, "000001");
}

TEST_F(LifecycleRaceTest, ADeleteArrivingWhileATrainingCommitsIsRefused) {
  ASSERT_TRUE(store_->Save("campus", *SmallModel(1)).ok());
  registry_.Install("campus", SmallModel(1), "000001");

  std::promise<Status> deleted;
  stage_hook_ = [&](std::string_view stage, const std::string& site) {
    if (stage == "train:trained") deleted.set_value(Delete(site));
  };
  Status trained = StartTrain("campus", 2).get();
  stage_hook_ = nullptr;
  ASSERT_TRUE(trained.ok()) << trained.ToString();
  Status refused = deleted.get_future().get();
  EXPECT_EQ(refused.code(), StatusCode::kFailedPrecondition) << refused.ToString();
  EXPECT_EQ(refused.reason(), reason::kSiteTraining);
  EXPECT_EQ(registry_.Find("campus")->version, "000002");
  EXPECT_EQ(store_->ListVersions("campus").size(), 2u);
}

TEST_F(LifecycleRaceTest, TheWatcherNeverPutsAnOlderVersionBackOverATrainedOne) {
  ASSERT_TRUE(store_->Save("campus", *SmallModel(1)).ok());  // 000001, e.g. another replica's
  ModelDirWatcher watcher(store_.get(), &registry_);
  int hooked = 0;
  watcher.SetLoadedHookForTest([&](const std::string& site, const std::string& version) {
    // The watcher has loaded 000001 and not installed it yet: a training commits 000002 now.
    if (hooked++ == 0) {
      EXPECT_EQ(version, "000001");
      EXPECT_TRUE(StartTrain(site, 2).get().ok());
      EXPECT_EQ(registry_.Find(site)->version, "000002");
    }
  });
  watcher.SyncOnce();
  EXPECT_EQ(hooked, 1);
  ASSERT_NE(registry_.Find("campus"), nullptr);
  EXPECT_EQ(registry_.Find("campus")->version, "000002") << "the watcher put 000001 back";
  // The next pass sees 000002 serving and leaves it.
  watcher.SyncOnce();
  EXPECT_EQ(registry_.Find("campus")->version, "000002");
}

TEST_F(LifecycleRaceTest, AVersionLoadedBeforeADeleteDoesNotBringTheSiteBack) {
  ASSERT_TRUE(store_->Save("campus", *SmallModel(1)).ok());
  ModelDirWatcher watcher(store_.get(), &registry_);
  watcher.LoadAll();
  ASSERT_EQ(registry_.Find("campus")->version, "000001");
  ASSERT_TRUE(store_->Save("campus", *SmallModel(2)).ok());  // another replica stores 000002
  watcher.SetLoadedHookForTest([&](const std::string& site, const std::string& version) {
    EXPECT_EQ(version, "000002");
    EXPECT_TRUE(Delete(site).ok());
  });
  watcher.SyncOnce();
  EXPECT_FALSE(registry_.Get("campus").has_value()) << "a deleted site came back";
  EXPECT_FALSE(store_->HasSite("campus"));
}

}  // namespace
}  // namespace fabloc::server
