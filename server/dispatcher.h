// Dispatcher: a fixed pool of threads with a bounded queue, shared by the work of both protocols.
//
// The server runs two: one for localize requests (as many threads as cores, a queue of a few
// hundred) and a small one for training (one or two threads and no waiting room), so a long
// training job never takes more cores than its own threads. A full dispatcher refuses work at once
// with RESOURCE_EXHAUSTED instead of queueing without bound. A task whose deadline passes while it
// waits is not run: it is called with DEADLINE_EXCEEDED so it can only answer.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/status.h"
#include "server/thread_annotations.h"

namespace fabloc::server {

// Thread-safe.
class Dispatcher {
 public:
  using Clock = std::chrono::steady_clock;

  struct Options {
    std::string name = "work";  // names the dispatcher in errors ("localize queue is full")
    int threads = 2;            // at least 1
    // Tasks that may wait for a free thread. 0: a task is accepted only when a thread is idle.
    size_t queue_capacity = 256;
  };

  // Called exactly once per accepted task, on a pool thread. `admission` is OK when the task may
  // do its work, DEADLINE_EXCEEDED when its deadline passed while it waited (it must only answer).
  using Task = std::function<void(const Status& admission)>;

  explicit Dispatcher(Options options);
  ~Dispatcher();  // Shutdown()

  Dispatcher(const Dispatcher&) = delete;
  Dispatcher& operator=(const Dispatcher&) = delete;

  // Queues `task`. Errors (the task is then never called): RESOURCE_EXHAUSTED when every thread
  // is busy and the queue is full; UNAVAILABLE after Shutdown began.
  Status Submit(Clock::time_point deadline, Task task);
  Status Submit(Task task) { return Submit(Clock::time_point::max(), std::move(task)); }

  // Runs `work(admission)` on the calling thread, as a pool thread would, when a thread is idle
  // and nothing waits: the request is not handed over to another thread only for the caller to
  // wait for it. It takes that thread's place meanwhile, so the work running at once stays within
  // threads() and admission counts it as usual. False (and `work` not called) when the pool is
  // busy, has a queue, or is shutting down: Submit then.
  template <typename Work>
  bool TryRunHere(Clock::time_point deadline, Work&& work) {
    if (!TryTakeIdleThread()) return false;
    busy_.fetch_add(1, std::memory_order_relaxed);
    if (Clock::now() > deadline) {
      work(Status::DeadlineExceeded("deadline passed before the request could run"));
    } else {
      work(Status::Ok());
    }
    busy_.fetch_sub(1, std::memory_order_relaxed);
    ReturnIdleThread();
    return true;
  }

  // Refuses new work, runs every task already accepted, then joins the threads. Idempotent.
  void Shutdown();

  size_t queue_depth() const { return queued_.load(std::memory_order_relaxed); }
  size_t busy_threads() const { return busy_.load(std::memory_order_relaxed); }
  size_t queue_capacity() const { return options_.queue_capacity; }
  int threads() const { return options_.threads; }
  uint64_t rejected() const { return rejected_.load(std::memory_order_relaxed); }

 private:
  struct Item {
    Clock::time_point deadline;
    Task task;
  };
  void WorkerLoop();
  bool TryTakeIdleThread() FABLOC_EXCLUDES(mu_);
  void ReturnIdleThread() FABLOC_EXCLUDES(mu_);

  // Constant after construction.
  const Options options_;

  // Waits for the next task and an idle place to run it; false when stopping and everything
  // accepted has run.
  bool Take(Item* item) FABLOC_EXCLUDES(mu_);

  Mutex mu_;
  std::condition_variable_any cv_;
  std::deque<Item> queue_ FABLOC_GUARDED_BY(mu_);
  // Threads' places not running a task (a place runs a pool thread's task or a TryRunHere
  // caller's work).
  int idle_ FABLOC_GUARDED_BY(mu_) = 0;
  bool stopping_ FABLOC_GUARDED_BY(mu_) = false;

  std::atomic<size_t> queued_{0};
  std::atomic<size_t> busy_{0};
  std::atomic<uint64_t> rejected_{0};
  std::vector<std::thread> threads_;  // touched only by the constructor and Shutdown
  std::once_flag shutdown_once_;
};

}  // namespace fabloc::server
