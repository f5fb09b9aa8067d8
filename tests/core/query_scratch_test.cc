#include "core/query_scratch.h"

#include <barrier>
#include <set>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "core/knn.h"
#include "core/site_model.h"
#include "core/track_filter.h"
#include "tests/testing/small_model.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

const QueryScratch<std::vector<int>> kSlot;

void ExpectSameLocation(const Location& got, const Location& want) {
  EXPECT_EQ(got.building, want.building);
  EXPECT_EQ(got.floor, want.floor);
  EXPECT_EQ(got.x, want.x);
  EXPECT_EQ(got.y, want.y);
}

// Runs `work` on a fresh thread and waits for it.
template <typename Work>
void OnFreshThread(Work work) {
  std::thread thread(work);
  thread.join();
}

TEST(QueryScratchTest, NestedLeasesShareTheOutermostSet) {
  OnFreshThread([] {
    QueryScratchLease outer;
    std::vector<int>* outside = &kSlot.Get();
    {
      QueryScratchLease inner;
      EXPECT_EQ(&kSlot.Get(), outside);
    }
    // The inner lease ending does not return the outer one's set.
    EXPECT_EQ(&kSlot.Get(), outside);
  });
}

TEST(QueryScratchTest, LeasesHeldAtOnceGetDistinctSetsThatLaterLeasesReuse) {
  constexpr int kAtOnce = 3;
  const size_t made_before = CountQueryScratchSets().lent_sets;
  std::vector<std::vector<int>*> held(kAtOnce);
  std::barrier all_hold(kAtOnce);
  std::vector<std::thread> threads;
  for (int t = 0; t < kAtOnce; ++t) {
    threads.emplace_back([&, t] {
      QueryScratchLease lease;
      held[static_cast<size_t>(t)] = &kSlot.Get();
      all_hold.arrive_and_wait();  // no lease ends before every one has its set
    });
  }
  for (std::thread& thread : threads) thread.join();
  const std::set<std::vector<int>*> distinct(held.begin(), held.end());
  EXPECT_EQ(distinct.size(), static_cast<size_t>(kAtOnce));
  const size_t made = CountQueryScratchSets().lent_sets - made_before;
  EXPECT_LE(made, static_cast<size_t>(kAtOnce));

  // Five more threads, one after another: each is lent one of the idle sets, none is made.
  for (int t = 0; t < 5; ++t) {
    OnFreshThread([&] {
      QueryScratchLease lease;
      EXPECT_EQ(distinct.count(&kSlot.Get()), 1u);
    });
  }
  EXPECT_EQ(CountQueryScratchSets().lent_sets - made_before, made);
}

TEST(QueryScratchTest, AnObjectKeepsWhatTheLastCallLeftInIt) {
  OnFreshThread([] {
    QueryScratchLease lease;
    kSlot.Get().assign({7, 8, 9});
  });
  // The set that call used is idle again and lent first.
  OnFreshThread([] {
    QueryScratchLease lease;
    EXPECT_EQ(kSlot.Get(), (std::vector<int>{7, 8, 9}));
  });
}

TEST(QueryScratchTest, OutsideALeaseEachThreadUsesASetOfItsOwn) {
  const size_t before = CountQueryScratchSets().thread_sets;
  std::vector<int>* first = nullptr;
  std::vector<int>* second = nullptr;
  OnFreshThread([&] {
    first = &kSlot.Get();
    EXPECT_EQ(&kSlot.Get(), first);
    kSlot.Get().push_back(1);
  });
  // The first thread's set went with it; the second thread's starts empty.
  OnFreshThread([&] {
    second = &kSlot.Get();
    EXPECT_TRUE(second->empty());
  });
  EXPECT_EQ(CountQueryScratchSets().thread_sets - before, 2u);
}

// The serving entry points lease their scratch: threads that localize in turn, as the server's
// HTTP and gRPC threads do, share one set instead of keeping one each, and answer the same.
TEST(QueryScratchTest, ThreadsThatLocalizeInTurnShareOneSetAndAnswerAlike) {
  testing::SyntheticSiteOptions site;
  site.seed = 5;
  const std::vector<LabelledScan> scans = testing::MakeSyntheticSite(site);
  std::shared_ptr<const SiteModel> model = testing::SmallModel(5);
  ASSERT_NE(model, nullptr);
  auto knn = KnnLocalizer::Build(scans, KnnOptions{});
  ASSERT_TRUE(knn.ok()) << knn.status().ToString();
  const std::vector<Reading>& query = scans[3].readings;
  constexpr double kShifts[] = {-5.0, 0.0, 5.0};

  struct Answers {
    Location posterior, top1, knn, tracked;
  };
  auto answer_all = [&](Answers* out) {
    LocalizeOptions posterior;
    LocalizeOptions top1;
    top1.answer = AnswerMode::kTop1;
    auto a = model->Localize(query, posterior);
    auto b = model->Localize(query, top1);
    auto c = (*knn)->LocalizeAtBestShift(query, kShifts);
    auto d = LocalizeTracked(*model, query, posterior, TrackState{}, 0.0, 1000);
    ASSERT_TRUE(a.ok() && b.ok() && c.ok() && d.ok());
    *out = {a->location, b->location, c->location, d->result.location};
  };
  Answers want;
  OnFreshThread([&] { answer_all(&want); });

  const QueryScratchCounts before = CountQueryScratchSets();
  for (int t = 0; t < 6; ++t) {
    Answers got;
    OnFreshThread([&] { answer_all(&got); });
    ExpectSameLocation(got.posterior, want.posterior);
    ExpectSameLocation(got.top1, want.top1);
    ExpectSameLocation(got.knn, want.knn);
    ExpectSameLocation(got.tracked, want.tracked);
  }
  const QueryScratchCounts after = CountQueryScratchSets();
  EXPECT_EQ(after.thread_sets, before.thread_sets) << "a serving call used scratch outside a lease";
  EXPECT_EQ(after.lent_sets, before.lent_sets) << "the first thread's set was idle, yet another was made";
}

}  // namespace
}  // namespace fabloc
