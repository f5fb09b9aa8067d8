// Tests of Dispatcher: every accepted task runs once, a full pool refuses at once, an expired
// deadline is reported instead of running the work, Shutdown drains what was accepted, and
// TryRunHere runs work on the caller's thread only in an idle thread's place.
#include "server/dispatcher.h"

#include <atomic>
#include <future>
#include <thread>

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

TEST(DispatcherTest, TryRunHereRunsOnTheCallersThreadWhenAThreadIsIdle) {
  Dispatcher pool({"localize", 2, 4});
  std::thread::id ran_on;
  EXPECT_TRUE(pool.TryRunHere(Dispatcher::Clock::time_point::max(), [&](const Status& admission) {
    EXPECT_TRUE(admission.ok());
    ran_on = std::this_thread::get_id();
    EXPECT_EQ(pool.busy_threads(), 1u);
  }));
  EXPECT_EQ(ran_on, std::this_thread::get_id());
  EXPECT_EQ(pool.busy_threads(), 0u);
  // An expired deadline is answered, not run, as for a queued task.
  Status admission;
  EXPECT_TRUE(pool.TryRunHere(Dispatcher::Clock::now() - std::chrono::seconds(1),
                              [&](const Status& s) { admission = s; }));
  EXPECT_EQ(admission.code(), StatusCode::kDeadlineExceeded);
  pool.Shutdown();
  EXPECT_FALSE(pool.TryRunHere(Dispatcher::Clock::time_point::max(),
                               [](const Status&) { ADD_FAILURE() << "ran after Shutdown"; }));
}

TEST(DispatcherTest, TryRunHereTakesAThreadsPlaceSoTheBoundHolds) {
  Dispatcher pool({"localize", 1, 1});
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::promise<void> inside;
  std::atomic<int> running{0}, most{0};
  auto count = [&] {
    const int now = running.fetch_add(1) + 1;
    int seen = most.load();
    while (now > seen && !most.compare_exchange_weak(seen, now)) {}
  };
  // The caller holds the only thread's place...
  std::thread caller([&] {
    EXPECT_TRUE(pool.TryRunHere(Dispatcher::Clock::time_point::max(), [&](const Status&) {
      count();
      inside.set_value();
      gate.wait();
      running.fetch_sub(1);
    }));
  });
  inside.get_future().wait();
  // ...so a second caller must queue, the queued task waits instead of running beside it, and the
  // queue's one place is then taken.
  EXPECT_FALSE(pool.TryRunHere(Dispatcher::Clock::time_point::max(),
                               [](const Status&) { ADD_FAILURE() << "ran beyond the bound"; }));
  std::promise<void> queued_ran;
  ASSERT_TRUE(pool.Submit([&](const Status&) {
    count();
    running.fetch_sub(1);
    queued_ran.set_value();
  }).ok());
  EXPECT_EQ(pool.Submit([](const Status&) {}).code(), StatusCode::kResourceExhausted);
  std::future<void> done = queued_ran.get_future();
  EXPECT_EQ(done.wait_for(std::chrono::milliseconds(200)), std::future_status::timeout);
  release.set_value();
  caller.join();
  done.wait();
  EXPECT_EQ(most.load(), 1) << "at most threads() pieces of work at once";
  pool.Shutdown();
}

}  // namespace
}  // namespace fabloc::server
