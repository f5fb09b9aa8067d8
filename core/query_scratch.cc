// The pool of query scratch sets; see query_scratch.h.
#include "core/query_scratch.h"

#include <atomic>
#include <memory>
#include <mutex>
#include <vector>

namespace fabloc {
namespace {

// The objects of one set, by slot id, each made on its first use.
class ScratchSet {
 public:
  ScratchSet() = default;
  ScratchSet(const ScratchSet&) = delete;
  ScratchSet& operator=(const ScratchSet&) = delete;
  ~ScratchSet() {
    for (Object& object : objects_) {
      if (object.pointer) object.destroy(object.pointer);
    }
  }

  void* Get(size_t id, void* (*make)(), void (*destroy)(void*)) {
    if (id >= objects_.size()) objects_.resize(id + 1);
    Object& object = objects_[id];
    if (!object.pointer) object = {make(), destroy};
    return object.pointer;
  }

 private:
  struct Object {
    void* pointer = nullptr;
    void (*destroy)(void*) = nullptr;
  };
  std::vector<Object> objects_;
};

// Idle sets, the most recently returned (the warmest) lent first.
class SetPool {
 public:
  ScratchSet* Take() {
    std::lock_guard<std::mutex> lock(mu_);
    if (idle_.empty()) {
      ++made_;
      return new ScratchSet();
    }
    ScratchSet* set = idle_.back();
    idle_.pop_back();
    return set;
  }

  void Return(ScratchSet* set) {
    std::lock_guard<std::mutex> lock(mu_);
    idle_.push_back(set);
  }

  size_t made() {
    std::lock_guard<std::mutex> lock(mu_);
    return made_;
  }

 private:
  std::mutex mu_;
  std::vector<ScratchSet*> idle_;  // owned; sets live as long as the process
  size_t made_ = 0;
};

// Never destroyed: a thread still running at exit may return its set after static destructors ran.
SetPool& Pool() {
  static SetPool* pool = new SetPool();
  return *pool;
}

std::atomic<size_t> next_slot_id{0};
std::atomic<size_t> thread_sets_made{0};
thread_local ScratchSet* lent_set = nullptr;
thread_local std::unique_ptr<ScratchSet> own_set;

}  // namespace

namespace query_scratch_internal {

size_t NextSlotId() { return next_slot_id.fetch_add(1, std::memory_order_relaxed); }

void* SlotObject(size_t id, void* (*make)(), void (*destroy)(void*)) {
  ScratchSet* set = lent_set;
  if (!set) {
    if (!own_set) {
      own_set = std::make_unique<ScratchSet>();
      thread_sets_made.fetch_add(1, std::memory_order_relaxed);
    }
    set = own_set.get();
  }
  return set->Get(id, make, destroy);
}

}  // namespace query_scratch_internal

QueryScratchLease::QueryScratchLease() : outermost_(lent_set == nullptr) {
  if (outermost_) lent_set = Pool().Take();
}

QueryScratchLease::~QueryScratchLease() {
  if (!outermost_) return;
  ScratchSet* set = lent_set;
  lent_set = nullptr;
  Pool().Return(set);
}

QueryScratchCounts CountQueryScratchSets() {
  return {Pool().made(), thread_sets_made.load(std::memory_order_relaxed)};
}

}  // namespace fabloc
