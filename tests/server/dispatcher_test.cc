// Tests of Dispatcher: every accepted task runs once, a full pool refuses at once, an expired
// deadline is reported instead of running the work, and Shutdown drains what was accepted.
#include "server/dispatcher.h"

#include <atomic>
#include <future>

#include <gtest/gtest.h>

namespace fabloc::server {
namespace {

TEST(DispatcherTest, RunsEveryAcceptedTaskOnce) {
  Dispatcher pool({"test", 2, 1000});
  std::atomic<int> runs{0};
  for (int i = 0; i < 500; ++i) {
    ASSERT_TRUE(pool.Submit([&](const Status& admission) {
      EXPECT_TRUE(admission.ok());
      runs.fetch_add(1);
    }).ok());
  }
  pool.Shutdown();
  EXPECT_EQ(runs.load(), 500);
}

TEST(DispatcherTest, FullPoolRefusesAtOnceAndCounts) {
  Dispatcher pool({"localize", 1, 1});
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::promise<void> started;
  // One task occupies the thread, one waits in the queue; the third finds no room.
  ASSERT_TRUE(pool.Submit([&, gate](const Status&) {
    started.set_value();
    gate.wait();
  }).ok());
  started.get_future().wait();
  ASSERT_TRUE(pool.Submit([gate](const Status&) { gate.wait(); }).ok());
  Status refused = pool.Submit([](const Status&) { ADD_FAILURE() << "refused task ran"; });
  EXPECT_EQ(refused.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(refused.message().find("localize queue is full"), std::string::npos) << refused.message();
  EXPECT_EQ(pool.rejected(), 1u);
  EXPECT_EQ(pool.queue_depth(), 1u);
  release.set_value();
  pool.Shutdown();
}

TEST(DispatcherTest, ZeroCapacityAcceptsOnlyWhenAThreadIsIdle) {
  Dispatcher pool({"train", 1, 0});
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  // Accepted at once, even before the thread has reached its first wait.
  Status first = pool.Submit([gate](const Status&) { gate.wait(); });
  ASSERT_TRUE(first.ok()) << first.ToString();
  EXPECT_EQ(pool.Submit([](const Status&) {}).code(), StatusCode::kResourceExhausted);
  release.set_value();
  pool.Shutdown();
}

TEST(DispatcherTest, ExpiredDeadlineIsAnsweredNotRun) {
  Dispatcher pool({"localize", 1, 10});
  std::promise<Status> admission;
  const auto past = Dispatcher::Clock::now() - std::chrono::seconds(1);
  ASSERT_TRUE(pool.Submit(past, [&](const Status& s) { admission.set_value(s); }).ok());
  EXPECT_EQ(admission.get_future().get().code(), StatusCode::kDeadlineExceeded);
}

TEST(DispatcherTest, ShutdownDrainsAcceptedWorkThenRefuses) {
  Dispatcher pool({"localize", 1, 100});
  std::atomic<int> runs{0};
  for (int i = 0; i < 50; ++i) {
    ASSERT_TRUE(pool.Submit([&](const Status&) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      runs.fetch_add(1);
    }).ok());
  }
  pool.Shutdown();
  EXPECT_EQ(runs.load(), 50);
  EXPECT_EQ(pool.Submit([](const Status&) {}).code(), StatusCode::kUnavailable);
}

}  // namespace
}  // namespace fabloc::server
