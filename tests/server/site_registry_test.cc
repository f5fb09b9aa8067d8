// Tests of SiteRegistry: install and swap, training states, removal, and that a replaced model is
// freed as soon as the last request holding it lets go.
#include "server/site_registry.h"

#include <gtest/gtest.h>

#include "tests/testing/small_model.h"

namespace fabloc::server {
namespace {

using testing::SmallModel;

class SiteRegistryTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_a_ = new std::shared_ptr<const SiteModel>(SmallModel(1));
    model_b_ = new std::shared_ptr<const SiteModel>(SmallModel(2));
  }
  static void TearDownTestSuite() {
    delete model_a_;
    delete model_b_;
  }
  static std::shared_ptr<const SiteModel>* model_a_;
  static std::shared_ptr<const SiteModel>* model_b_;
};
std::shared_ptr<const SiteModel>* SiteRegistryTest::model_a_ = nullptr;
std::shared_ptr<const SiteModel>* SiteRegistryTest::model_b_ = nullptr;

TEST_F(SiteRegistryTest, UnknownSiteHasNoModelAndNoEntry) {
  SiteRegistry registry;
  EXPECT_EQ(registry.Find("nowhere"), nullptr);
  EXPECT_FALSE(registry.Get("nowhere").has_value());
  EXPECT_EQ(registry.Remove("nowhere").code(), StatusCode::kNotFound);
}

TEST_F(SiteRegistryTest, InstallSwapsAndHandlesKeepTheOldModelAlive) {
  SiteRegistry registry;
  registry.Install("campus", *model_a_, "000001");
  ModelHandle in_flight = registry.Find("campus");
  ASSERT_NE(in_flight, nullptr);
  EXPECT_EQ(in_flight->version, "000001");
  EXPECT_GT(in_flight->memory_bytes, 0u);

  registry.Install("campus", *model_b_, "000002");
  EXPECT_EQ(registry.Find("campus")->version, "000002");
  EXPECT_EQ(registry.Find("campus")->model, *model_b_);
  // The request that started on version 1 still holds it, intact.
  EXPECT_EQ(in_flight->model, *model_a_);

  std::weak_ptr<const ServedModel> old = in_flight;
  in_flight.reset();
  EXPECT_TRUE(old.expired()) << "the replaced model must be freed when its last request ends";
}

TEST_F(SiteRegistryTest, FirstTrainingShowsTrainingThenServing) {
  SiteRegistry registry;
  ASSERT_TRUE(registry.BeginTraining("new-site").ok());
  EXPECT_EQ(registry.Get("new-site")->state, SiteState::kTraining);
  EXPECT_EQ(registry.BeginTraining("new-site").code(), StatusCode::kAborted);
  EXPECT_EQ(registry.Remove("new-site").code(), StatusCode::kFailedPrecondition);

  registry.Install("new-site", *model_a_, "000001");
  SiteSnapshot during = *registry.Get("new-site");
  EXPECT_EQ(during.state, SiteState::kServing);
  EXPECT_TRUE(during.retraining);
  registry.EndTraining("new-site", Status::Ok(), false);
  SiteSnapshot after = *registry.Get("new-site");
  EXPECT_EQ(after.state, SiteState::kServing);
  EXPECT_FALSE(after.retraining);
}

TEST_F(SiteRegistryTest, FailedFirstTrainingIsDroppedOrKeptAsFailed) {
  SiteRegistry registry;
  ASSERT_TRUE(registry.BeginTraining("dropped").ok());
  registry.EndTraining("dropped", Status::InvalidArgument("bad scans"), /*keep_failed=*/false);
  EXPECT_FALSE(registry.Get("dropped").has_value());

  ASSERT_TRUE(registry.BeginTraining("kept").ok());
  registry.EndTraining("kept", Status::InvalidArgument("bad scans"), /*keep_failed=*/true);
  ASSERT_TRUE(registry.Get("kept").has_value());
  EXPECT_EQ(registry.Get("kept")->state, SiteState::kFailed);
  EXPECT_NE(registry.Get("kept")->error.find("bad scans"), std::string::npos);
}

TEST_F(SiteRegistryTest, FailedRetrainKeepsServingTheOldModel) {
  SiteRegistry registry;
  registry.Install("campus", *model_a_, "000001");
  ASSERT_TRUE(registry.BeginTraining("campus").ok());
  registry.EndTraining("campus", Status::Internal("disk full"), false);
  SiteSnapshot snap = *registry.Get("campus");
  EXPECT_EQ(snap.state, SiteState::kServing);
  EXPECT_EQ(snap.served->version, "000001");
  EXPECT_NE(snap.error.find("disk full"), std::string::npos);
}

TEST_F(SiteRegistryTest, LoadFailureWithoutModelIsFailedAndListedInOrder) {
  SiteRegistry registry;
  registry.RecordFailure("zeta", "000001.fabloc: checksum mismatch");
  registry.Install("alpha", *model_a_, "000003");
  std::vector<SiteSnapshot> sites = registry.List();
  ASSERT_EQ(sites.size(), 2u);
  EXPECT_EQ(sites[0].name, "alpha");
  EXPECT_EQ(sites[0].state, SiteState::kServing);
  EXPECT_EQ(sites[1].name, "zeta");
  EXPECT_EQ(sites[1].state, SiteState::kFailed);
  EXPECT_TRUE(registry.Remove("zeta").ok());
  EXPECT_EQ(registry.List().size(), 1u);
}

}  // namespace
}  // namespace fabloc::server
