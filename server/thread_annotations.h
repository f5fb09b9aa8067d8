// Clang thread-safety analysis (-Wthread-safety): the attribute macros, and a Mutex and MutexLock
// the analysis understands (libstdc++'s std::mutex carries no annotations).
//
// Members shared between threads are declared FABLOC_GUARDED_BY(mu_) and helpers that expect the
// lock held FABLOC_REQUIRES(mu_), so clang with -Werror=thread-safety (tools/thread_safety.sh, run
// by tools/test.sh) refuses code that touches them unlocked. Other compilers see empty macros.
// The FABLOC_ prefix keeps them apart from abseil's unprefixed GUARDED_BY, which gRPC pulls in.
#pragma once

#include <condition_variable>
#include <mutex>

#if defined(__clang__)
#define FABLOC_THREAD_ATTRIBUTE(x) __attribute__((x))
#else
#define FABLOC_THREAD_ATTRIBUTE(x)
#endif

#define FABLOC_CAPABILITY(x) FABLOC_THREAD_ATTRIBUTE(capability(x))
#define FABLOC_SCOPED_CAPABILITY FABLOC_THREAD_ATTRIBUTE(scoped_lockable)
#define FABLOC_GUARDED_BY(x) FABLOC_THREAD_ATTRIBUTE(guarded_by(x))
#define FABLOC_PT_GUARDED_BY(x) FABLOC_THREAD_ATTRIBUTE(pt_guarded_by(x))
#define FABLOC_REQUIRES(...) FABLOC_THREAD_ATTRIBUTE(requires_capability(__VA_ARGS__))
#define FABLOC_EXCLUDES(...) FABLOC_THREAD_ATTRIBUTE(locks_excluded(__VA_ARGS__))
#define FABLOC_ACQUIRE(...) FABLOC_THREAD_ATTRIBUTE(acquire_capability(__VA_ARGS__))
#define FABLOC_RELEASE(...) FABLOC_THREAD_ATTRIBUTE(release_capability(__VA_ARGS__))
#define FABLOC_NO_THREAD_SAFETY_ANALYSIS FABLOC_THREAD_ATTRIBUTE(no_thread_safety_analysis)

namespace fabloc::server {

// A std::mutex the analysis knows as a capability. Also BasicLockable, for
// std::condition_variable_any.
class FABLOC_CAPABILITY("mutex") Mutex {
 public:
  void lock() FABLOC_ACQUIRE() { mu_.lock(); }
  void unlock() FABLOC_RELEASE() { mu_.unlock(); }

 private:
  std::mutex mu_;
};

// Holds a Mutex for its scope.
class FABLOC_SCOPED_CAPABILITY MutexLock {
 public:
  explicit MutexLock(Mutex* mu) FABLOC_ACQUIRE(mu) : mu_(mu) { mu_->lock(); }
  ~MutexLock() FABLOC_RELEASE() { mu_->unlock(); }
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

  // Waits on `cv` until notified (or a spurious wake-up); the lock is released meanwhile and held
  // again on return. Callers loop on their condition, which the analysis can check.
  void Wait(std::condition_variable_any* cv) { cv->wait(*mu_); }
  // As Wait, until `deadline` at the latest.
  template <typename TimePoint>
  void WaitUntil(std::condition_variable_any* cv, TimePoint deadline) {
    cv->wait_until(*mu_, deadline);
  }

 private:
  Mutex* const mu_;
};

}  // namespace fabloc::server
