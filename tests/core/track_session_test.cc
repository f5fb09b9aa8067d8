// One scan of a track through its token on a real trained model: what continues a track, what
// restarts it (and says why), and what is refused.
#include "core/track_session.h"

#include <gtest/gtest.h>

#include <string>

#include "core/track_token.h"
#include "tests/testing/small_model.h"

namespace fabloc {
namespace {

constexpr int64_t kNow = 1'765'000'000'000;

class TrackSessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::SyntheticSiteOptions site;
    site.buildings = 1;
    scans_ = testing::MakeSyntheticSite(site);
    model_ = testing::SmallModel(1);
    ASSERT_NE(model_, nullptr);
  }

  StatusOr<TrackStep> Step(const std::string& token, int64_t timestamp_ms, int64_t now_ms = kNow,
                           const std::string& site = "campus", const std::string& version = "0001",
                           const SiteModel* model = nullptr, size_t scan = 0) {
    TrackScan s;
    s.site = site;
    s.model_version = version;
    s.token = token;
    s.timestamp_ms = timestamp_ms;
    s.now_ms = now_ms;
    return LocalizeInTrack(model ? *model : *model_, s, scans_[scan].readings, LocalizeOptions());
  }

  std::vector<LabelledScan> scans_;
  std::shared_ptr<const SiteModel> model_;
};

TEST_F(TrackSessionTest, AFreshTrackAnswersLikeASingleScanAndHandsOutAToken) {
  StatusOr<TrackStep> first = Step("", kNow);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  StatusOr<LocalizeResult> alone = model_->Localize(scans_[0].readings, LocalizeOptions());
  ASSERT_TRUE(alone.ok());
  EXPECT_EQ(first->result.location.x, alone->location.x);
  EXPECT_EQ(first->result.location.floor, alone->location.floor);
  EXPECT_EQ(first->reset, TrackResetReason::kNone);
  EXPECT_FALSE(first->token.empty());
  EXPECT_LT(first->token.size(), kMaxTrackTokenChars);

  StatusOr<TrackStep> second = Step(first->token, kNow + 3000, kNow + 3000);
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  EXPECT_EQ(second->reset, TrackResetReason::kNone);
  EXPECT_NE(second->token, first->token);
}

TEST_F(TrackSessionTest, AlteredTruncatedAndForeignTokensAreRefusedNamingTrackToken) {
  StatusOr<TrackStep> first = Step("", kNow);
  ASSERT_TRUE(first.ok());
  const std::string& token = first->token;
  std::string altered = token;
  altered[altered.size() / 2] = altered[altered.size() / 2] == 'x' ? 'y' : 'x';
  const std::string truncated = token.substr(0, token.size() - 5);
  for (const std::string& bad : {altered, truncated}) {
    StatusOr<TrackStep> refused = Step(bad, kNow + 1000, kNow + 1000);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find("track_token"), std::string::npos) << refused.status().message();
  }
  StatusOr<TrackStep> other_site = Step(token, kNow + 1000, kNow + 1000, "library");
  ASSERT_FALSE(other_site.ok());
  EXPECT_EQ(other_site.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(other_site.status().message().find("track_token"), std::string::npos);
  EXPECT_NE(other_site.status().message().find("campus"), std::string::npos);
}

TEST_F(TrackSessionTest, AnotherModelUnderTheSameVersionNameCannotBeMisledByTheToken) {
  StatusOr<TrackStep> first = Step("", kNow);
  ASSERT_TRUE(first.ok());
  std::shared_ptr<const SiteModel> other = testing::SmallModel(2);
  StatusOr<TrackStep> refused = Step(first->token, kNow + 1000, kNow + 1000, "campus", "0001", other.get());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
}

TEST_F(TrackSessionTest, ResetsSayWhy) {
  StatusOr<TrackStep> first = Step("", kNow);
  ASSERT_TRUE(first.ok());
  const std::string& token = first->token;
  struct Case {
    int64_t timestamp_ms, now_ms;
    std::string version;
    TrackResetReason reason;
  };
  const Case cases[] = {
      {kNow + 1000, kNow + 1000, "0002", TrackResetReason::kModelChanged},
      {kNow + 11 * 60'000, kNow + 11 * 60'000, "0001", TrackResetReason::kExpired},
      {kNow - 1000, kNow + 1000, "0001", TrackResetReason::kTimeWentBackwards},
      {kNow + 121'000, kNow + 121'000, "0001", TrackResetReason::kGap},
  };
  for (const Case& c : cases) {
    StatusOr<TrackStep> step = Step(token, c.timestamp_ms, c.now_ms, "campus", c.version);
    ASSERT_TRUE(step.ok()) << step.status().ToString();
    EXPECT_EQ(step->reset, c.reason) << step->reset_message;
    EXPECT_FALSE(step->reset_message.empty());
    // A restarted track answers like a single scan and carries on with a fresh token.
    StatusOr<LocalizeResult> alone = model_->Localize(scans_[0].readings, LocalizeOptions());
    EXPECT_EQ(step->result.location.x, alone->location.x);
    StatusOr<TrackToken> next = ParseTrackToken(step->token);
    ASSERT_TRUE(next.ok());
    EXPECT_EQ(next->model_version, c.version);
  }
}

TEST_F(TrackSessionTest, NegativeTimestampIsAnInvalidArgument) {
  StatusOr<TrackStep> step = Step("", -5);
  ASSERT_FALSE(step.ok());
  EXPECT_NE(step.status().message().find("timestamp_ms"), std::string::npos);
}

TEST_F(TrackSessionTest, TrackParametersAndTheTokenKeySurviveSaveAndLoad) {
  StatusOr<TrackStep> first = Step("", kNow);
  ASSERT_TRUE(first.ok());
  auto loaded = SiteModel::Deserialize(model_->Serialize(), "round trip");
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  const TrackParams& a = TrackParamsOf(*model_);
  const TrackParams& b = TrackParamsOf(**loaded);
  EXPECT_EQ(a.enabled, b.enabled);
  EXPECT_EQ(a.speed_mps, b.speed_mps);
  EXPECT_EQ(a.evidence_scale, b.evidence_scale);
  EXPECT_EQ(a.mix, b.mix);
  EXPECT_EQ(a.reset_support, b.reset_support);
  // A replica that loaded the stored model accepts the token the training one issued.
  StatusOr<TrackStep> next = Step(first->token, kNow + 2000, kNow + 2000, "campus", "0001", loaded->get());
  ASSERT_TRUE(next.ok()) << next.status().ToString();
  EXPECT_EQ(next->reset, TrackResetReason::kNone);
}

}  // namespace
}  // namespace fabloc
