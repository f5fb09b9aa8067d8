// Query scratch: the buffers the engine reuses from one query to the next (sums per place, lanes
// per training scan, stamps), lent to one call at a time from a process-wide pool of sets.
//
// Why not thread_local: a thread-local buffer stays with every thread that ever ran a query. In
// the server every HTTP and gRPC thread that ran a request inline keeps one set, so its memory
// would grow as threads x site (about 2 MB a thread for UJIIndoorLoc, twenty times that for a site
// twenty times larger). Lent from a pool there are only as many sets as calls ever ran at once:
// the localize pool's places.
//
// Use: an engine entry point (SiteModel::Localize, the KnnLocalizer searches, LocalizeTracked)
// holds a QueryScratchLease for the call; a function that needs a buffer declares
//     static const QueryScratch<std::vector<double>> kept_slot;
//     std::vector<double>& kept = kept_slot.Get();
// and gets that buffer of the set lent to the call. A buffer's contents at the start of a call are
// whatever an earlier call left there (any earlier call, on any thread): clear or stamp it, as
// with a thread_local. State that must travel with a buffer (a stamp's generation) belongs in the
// same object. Called outside any lease, Get() uses a set of the calling thread's own, as a
// thread_local would (QueryScratchCounts says how many such sets were ever made).
//
// Thread-safe. A set is used by one thread at a time: the lease's holder.
#pragma once

#include <cstddef>

namespace fabloc {

namespace query_scratch_internal {
// A fresh id for one QueryScratch slot.
size_t NextSlotId();
// The calling thread's object of slot `id` in its current set, made by `make` the first time.
void* SlotObject(size_t id, void* (*make)(), void (*destroy)(void*));
}  // namespace query_scratch_internal

// Lends a set to this thread for its scope. A lease taken while the thread already holds one
// shares the outer lease's set, so entry points may call each other.
class QueryScratchLease {
 public:
  QueryScratchLease();
  ~QueryScratchLease();
  QueryScratchLease(const QueryScratchLease&) = delete;
  QueryScratchLease& operator=(const QueryScratchLease&) = delete;

 private:
  bool outermost_;
};

// One reusable object of type T (default-constructed) in every set. Declare it as a function-local
// or namespace-scope static.
template <typename T>
class QueryScratch {
 public:
  QueryScratch() : id_(query_scratch_internal::NextSlotId()) {}
  QueryScratch(const QueryScratch&) = delete;
  QueryScratch& operator=(const QueryScratch&) = delete;

  T& Get() const {
    return *static_cast<T*>(query_scratch_internal::SlotObject(
        id_, []() -> void* { return new T(); }, [](void* object) { delete static_cast<T*>(object); }));
  }

 private:
  const size_t id_;
};

struct QueryScratchCounts {
  size_t lent_sets = 0;    // sets the pool made for leases (as many as leases ever held at once)
  size_t thread_sets = 0;  // sets made for threads that used scratch outside any lease
};
QueryScratchCounts CountQueryScratchSets();

}  // namespace fabloc
