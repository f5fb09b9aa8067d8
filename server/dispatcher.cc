// Dispatcher: fixed thread pool, bounded queue, deadline check at dequeue.
#include "server/dispatcher.h"

#include <algorithm>
#include <utility>

namespace fabloc::server {

Dispatcher::Dispatcher(Options options) : options_([&] {
  Options o = std::move(options);
  o.threads = std::max(1, o.threads);
  return o;
}()) {
  // Threads count as idle from the start, so a dispatcher without a queue accepts work at once
  // even before its threads have reached their first wait.
  {
    MutexLock lock(&mu_);
    idle_ = options_.threads;
  }
  threads_.reserve(options_.threads);
  for (int i = 0; i < options_.threads; ++i) threads_.emplace_back([this] { WorkerLoop(); });
}

Dispatcher::~Dispatcher() { Shutdown(); }

Status Dispatcher::Submit(Clock::time_point deadline, Task task) {
  {
    MutexLock lock(&mu_);
    if (stopping_) return Status::Unavailable(options_.name + " dispatcher is shutting down");
    // Queued tasks count against idle threads first, so `idle_ + capacity` bounds what waits.
    if (queue_.size() >= options_.queue_capacity + static_cast<size_t>(idle_)) {
      rejected_.fetch_add(1, std::memory_order_relaxed);
      return Status::ResourceExhausted(
          options_.name + " queue is full (" + std::to_string(options_.threads) + " threads busy, " +
          std::to_string(options_.queue_capacity) + " waiting); retry later");
    }
    queue_.push_back(Item{deadline, std::move(task)});
    queued_.store(queue_.size(), std::memory_order_relaxed);
  }
  cv_.notify_one();
  return Status::Ok();
}

bool Dispatcher::Take(Item* item) {
  MutexLock lock(&mu_);
  // A queued task waits for an idle place: a TryRunHere caller may hold one of the threads'.
  while (!(stopping_ && queue_.empty()) && !(!queue_.empty() && idle_ > 0)) lock.Wait(&cv_);
  if (queue_.empty()) return false;  // stopping, and everything accepted has run
  --idle_;
  *item = std::move(queue_.front());
  queue_.pop_front();
  queued_.store(queue_.size(), std::memory_order_relaxed);
  return true;
}

void Dispatcher::WorkerLoop() {
  Item item;
  while (Take(&item)) {
    busy_.fetch_add(1, std::memory_order_relaxed);
    if (Clock::now() > item.deadline) {
      item.task(Status::DeadlineExceeded("deadline passed while the request waited in the " +
                                         options_.name + " queue"));
    } else {
      item.task(Status::Ok());
    }
    item.task = nullptr;  // release captures before counting the thread idle again
    busy_.fetch_sub(1, std::memory_order_relaxed);
    MutexLock lock(&mu_);
    ++idle_;
  }
}

bool Dispatcher::TryTakeIdleThread() {
  MutexLock lock(&mu_);
  if (stopping_ || !queue_.empty() || idle_ <= 0) return false;
  --idle_;
  return true;
}

void Dispatcher::ReturnIdleThread() {
  bool waiting;
  {
    MutexLock lock(&mu_);
    ++idle_;
    waiting = !queue_.empty();
  }
  if (waiting) cv_.notify_one();
}

void Dispatcher::Shutdown() {
  std::call_once(shutdown_once_, [this] {
    {
      MutexLock lock(&mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    for (std::thread& t : threads_) t.join();
  });
}

}  // namespace fabloc::server
