// Tests of TrainingLeases and TrainingLease on a real registry and model directory: admission
// order, the bounded waiting room, the client's deadline and cancellation while waiting, the
// commit that never replaces a newer version, and the clean-up on every way out.
#include "server/training_lease.h"

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "server/error_reason.h"
#include "tests/testing/server_process.h"
#include "tests/testing/small_model.h"

namespace fabloc::server {
namespace {

using Clock = TrainingLeases::Clock;
using testing::SmallModel;

class TrainingLeaseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto store = ModelStore::Open(dir_.path());
    ASSERT_TRUE(store.ok());
    store_ = std::move(*store);
  }
  std::unique_ptr<TrainingLease> Admit(TrainingLeases& leases, const std::string& site) {
    auto lease = leases.Admit(site, false);
    EXPECT_TRUE(lease.ok()) << lease.status().ToString();
    return lease.ok() ? std::move(*lease) : nullptr;
  }

  testing::ScopedTempDir dir_;
  std::unique_ptr<ModelStore> store_;
  SiteRegistry registry_;
};

TEST_F(TrainingLeaseTest, OnlyAFullQueueIsRefusedAndTheWaitingGoInAdmissionOrder) {
  TrainingLeases leases(&registry_, store_.get(), /*slots=*/1, /*queue=*/2);
  auto first = Admit(leases, "a");
  // The same site twice is refused while there is room for others.
  auto again = leases.Admit("a", false);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.status().code(), StatusCode::kAborted);
  EXPECT_EQ(again.status().reason(), reason::kSiteTraining);
  auto second = Admit(leases, "b");
  auto third = Admit(leases, "c");
  ASSERT_TRUE(first && second && third);
  EXPECT_EQ(first->ahead_at_admission(), 0);
  EXPECT_EQ(second->ahead_at_admission(), 1);
  EXPECT_EQ(third->ahead_at_admission(), 2);
  auto refused = leases.Admit("d", false);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(refused.status().reason(), reason::kTrainQueueFull);
  EXPECT_FALSE(registry_.Get("d").has_value()) << "a refused training leaves no trace";


  ASSERT_TRUE(first->AwaitSlot(Clock::time_point::max()).ok());
  EXPECT_EQ(leases.running(), 1);
  EXPECT_EQ(leases.waiting(), 2);
  // The third cannot overtake the second, even when a slot is free.
  std::atomic<bool> third_started{false};
  std::thread third_waits([&] {
    EXPECT_TRUE(third->AwaitSlot(Clock::time_point::max()).ok());
    third_started.store(true);
  });
  first.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_FALSE(third_started.load()) << "the third training overtook the second";
  ASSERT_TRUE(second->AwaitSlot(Clock::time_point::max()).ok());
  second.reset();
  third_waits.join();
  EXPECT_TRUE(third_started.load());
  third.reset();
  EXPECT_EQ(leases.running(), 0);
  EXPECT_EQ(leases.waiting(), 0);
  EXPECT_TRUE(registry_.List().empty()) << "ended trainings without a model leave no site behind";
}

TEST_F(TrainingLeaseTest, AWaitEndsAtTheDeadlineOrOnCancellationAndFreesItsPlace) {
  TrainingLeases leases(&registry_, store_.get(), 1, 1);
  auto running = Admit(leases, "busy");
  ASSERT_TRUE(running && running->AwaitSlot(Clock::time_point::max()).ok());

  auto late = Admit(leases, "late");
  ASSERT_TRUE(late);
  Status s = late->AwaitSlot(Clock::now() + std::chrono::milliseconds(100));
  EXPECT_EQ(s.code(), StatusCode::kDeadlineExceeded) << s.ToString();
  EXPECT_EQ(leases.waiting(), 0) << "the expired training still holds its place";
  late.reset();
  EXPECT_FALSE(registry_.Get("late").has_value());

  auto cancelled = Admit(leases, "gone");
  ASSERT_TRUE(cancelled);
  std::atomic<bool> client_left{false};
  std::thread leave([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    client_left.store(true);
  });
  s = cancelled->AwaitSlot(Clock::time_point::max(), [&] { return client_left.load(); });
  leave.join();
  EXPECT_EQ(s.code(), StatusCode::kCancelled) << s.ToString();
  cancelled.reset();
  // Its place is free again.
  auto next = Admit(leases, "next");
  EXPECT_NE(next, nullptr);
}

TEST_F(TrainingLeaseTest, CommitStoresServesAndNeverReplacesANewerVersion) {
  TrainingLeases leases(&registry_, store_.get(), 1, 0);
  auto lease = Admit(leases, "campus");
  ASSERT_TRUE(lease && lease->AwaitSlot(Clock::time_point::max()).ok());
  EXPECT_EQ(registry_.Get("campus")->state, SiteState::kTraining);
  auto version = lease->Commit(SmallModel(1));
  ASSERT_TRUE(version.ok()) << version.status().ToString();
  EXPECT_EQ(*version, "000001");
  EXPECT_TRUE(lease->installed());
  lease.reset();
  EXPECT_EQ(registry_.Find("campus")->version, "000001");
  EXPECT_FALSE(registry_.Get("campus")->retraining);

  // A newer version (7, another replica's) serves by the time this training commits: the training
  // stores its own (000002, the next free number here) but does not put it over version 7.
  registry_.Install("campus", SmallModel(2), "000007");
  lease = Admit(leases, "campus");
  ASSERT_TRUE(lease && lease->AwaitSlot(Clock::time_point::max()).ok());
  version = lease->Commit(SmallModel(3));
  ASSERT_TRUE(version.ok());
  EXPECT_EQ(*version, "000002");
  EXPECT_FALSE(lease->installed());
  lease.reset();
  EXPECT_EQ(registry_.Find("campus")->version, "000007");
}

TEST_F(TrainingLeaseTest, AFailedTrainingLeavesTheOldModelAndItsError) {
  TrainingLeases leases(&registry_, nullptr, 1, 0);
  registry_.Install("campus", SmallModel(1), "000001");
  {
    auto lease = Admit(leases, "campus");
    ASSERT_TRUE(lease && lease->AwaitSlot(Clock::time_point::max()).ok());
    lease->RecordFailure(Status::InvalidArgument("scans: nothing heard"));
  }
  auto snap = registry_.Get("campus");
  ASSERT_TRUE(snap);
  EXPECT_EQ(snap->served->version, "000001");
  EXPECT_FALSE(snap->retraining);
  EXPECT_NE(snap->error.find("nothing heard"), std::string::npos);

  // The startup training of a site without a model leaves it listed as FAILED.
  {
    auto lease = leases.Admit("lobby", /*startup=*/true);
    ASSERT_TRUE(lease.ok());
    (*lease)->RecordFailure(Status::NotFound("lobby.csv: no such file"));
  }
  ASSERT_TRUE(registry_.Get("lobby"));
  EXPECT_EQ(registry_.Get("lobby")->state, SiteState::kFailed);

  // Without a model directory the versions count in memory.
  auto lease = Admit(leases, "campus");
  ASSERT_TRUE(lease && lease->AwaitSlot(Clock::time_point::max()).ok());
  auto version = lease->Commit(SmallModel(2));
  ASSERT_TRUE(version.ok());
  EXPECT_EQ(*version, "000002");
}

}  // namespace
}  // namespace fabloc::server
