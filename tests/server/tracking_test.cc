// Tracking through the real server: track tokens round trip over gRPC and HTTP, bad tokens are
// refused naming track_token, a retrain resets a track, LocalizeBatch answers like the single
// calls (and, replayed, like core's replay of them) and answers every scan (listing the ones that failed alone), and two replicas behind nginx answer alternate scans of a track exactly as one replica
// answers them all.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/client.h"
#include "core/track_replay.h"
#include "core/track_sequences.h"
#include "tests/testing/http_call.h"
#include "tests/testing/nginx_balancer.h"
#include "tests/testing/server_process.h"
#include "tests/testing/uji_subset.h"

namespace fabloc::server {
namespace {

using client::Protocol;
using testing::ServerProcess;

constexpr char kSite[] = "campus";
constexpr size_t kRows = 400;
constexpr int64_t kStart = 1'765'000'000'000;

std::unique_ptr<client::Client> Connect(Protocol protocol, const std::string& address) {
  client::ClientOptions options;
  options.address = address;
  options.timeout = std::chrono::seconds(60);
  StatusOr<std::unique_ptr<client::Client>> made = client::NewClient(protocol, options);
  EXPECT_TRUE(made.ok()) << made.status().ToString();
  return made.ok() ? std::move(made).value() : nullptr;
}

std::string Train(client::Client* client, const std::string& site, const std::vector<LabelledScan>& scans) {
  client::TrainCall call;
  call.site = site;
  call.options.set_pzge(testing::kTestPzge);
  call.options.set_pzgne(testing::kTestPzgne);
  StatusOr<fabloc::v1::TrainResponse> trained = client->Train(call, scans);
  EXPECT_TRUE(trained.ok()) << trained.status().ToString();
  return trained.ok() ? trained->site().model_version() : "";
}

fabloc::v1::LocalizeRequest Request(const LabelledScan& scan, int64_t timestamp_ms, const std::string& token) {
  fabloc::v1::LocalizeRequest request;
  request.set_site(kSite);
  for (const Reading& reading : scan.readings) {
    fabloc::v1::Reading* r = request.add_readings();
    r->set_bssid(reading.bssid);
    r->set_rssi_dbm(reading.rssi_dbm);
  }
  request.set_timestamp_ms(timestamp_ms);
  request.set_track_token(token);
  return request;
}

// A walk: the longest track of the training slice (one user's scans in time order), every other
// scan, with phone timestamps 3 s apart.
std::vector<LabelledScan> Walk(const std::vector<LabelledScan>& scans, size_t length) {
  std::vector<std::vector<size_t>> tracks = SplitIntoTracks(scans);
  const auto longest = std::max_element(tracks.begin(), tracks.end(),
                                        [](const auto& a, const auto& b) { return a.size() < b.size(); });
  std::vector<LabelledScan> walk;
  for (size_t k = 0; k < longest->size() && walk.size() < length; k += 2) walk.push_back(scans[(*longest)[k]]);
  return walk;
}

// Localizes `walk` as one track, scan k through clients[k % clients.size()].
std::vector<fabloc::v1::LocalizeResponse> Follow(const std::vector<client::Client*>& clients,
                                                 const std::vector<LabelledScan>& walk) {
  std::vector<fabloc::v1::LocalizeResponse> answers;
  std::string token;
  for (size_t k = 0; k < walk.size(); ++k) {
    StatusOr<fabloc::v1::LocalizeResponse> answer =
        clients[k % clients.size()]->Localize(Request(walk[k], kStart + 3000 * static_cast<int64_t>(k), token));
    EXPECT_TRUE(answer.ok()) << "scan " << k << ": " << answer.status().ToString();
    if (!answer.ok()) break;
    EXPECT_FALSE(answer->track_token().empty());
    EXPECT_LT(answer->track_token().size(), 1024u);
    token = answer->track_token();
    answers.push_back(*answer);
  }
  return answers;
}

void ExpectSameAnswers(const std::vector<fabloc::v1::LocalizeResponse>& a,
                       const std::vector<fabloc::v1::LocalizeResponse>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].location().building(), b[k].location().building()) << "scan " << k;
    EXPECT_EQ(a[k].location().floor(), b[k].location().floor()) << "scan " << k;
    EXPECT_DOUBLE_EQ(a[k].location().x(), b[k].location().x()) << "scan " << k;
    EXPECT_DOUBLE_EQ(a[k].location().y(), b[k].location().y()) << "scan " << k;
    EXPECT_DOUBLE_EQ(a[k].confidence(), b[k].confidence()) << "scan " << k;
    EXPECT_EQ(a[k].has_track_reset(), b[k].has_track_reset()) << "scan " << k;
  }
}

// A LocalizeRequest JSON body with one reading and `token`.
std::string RawRequest(const std::string& bssid, const std::string& token) {
  nlohmann::json reading = nlohmann::json::object();
  reading["bssid"] = bssid;
  reading["rssiDbm"] = -60;
  nlohmann::json body = nlohmann::json::object();
  body["readings"] = nlohmann::json::array({reading});
  body["trackToken"] = token;
  return body.dump();
}

class TrackingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    csv_ = work_.path() + "/site.csv";
    ASSERT_TRUE(testing::WriteUjiSubset(csv_, kRows));
    scans_ = testing::ReadScans(csv_);
    walk_ = Walk(scans_, 12);
    ASSERT_GE(walk_.size(), 6u);
  }
  // A server with kSite trained on scans_, and a gRPC and an HTTP client of it, in served_.
  void StartTrained() {
    served_.server = ServerProcess::Start({});
    ASSERT_NE(served_.server, nullptr);
    served_.grpc = Connect(Protocol::kGrpc, served_.server->grpc_target());
    served_.http = Connect(Protocol::kHttp, "127.0.0.1:" + std::to_string(served_.server->http_port()));
    ASSERT_FALSE(Train(served_.grpc.get(), kSite, scans_).empty()) << served_.server->Log();
  }
  struct Served {
    std::unique_ptr<ServerProcess> server;
    std::unique_ptr<client::Client> grpc;
    std::unique_ptr<client::Client> http;
  };
  Served served_;
  testing::ScopedTempDir work_{"fabloc-tracking"};
  std::string csv_;
  std::vector<LabelledScan> scans_;
  std::vector<LabelledScan> walk_;
};

TEST_F(TrackingTest, TokensRoundTripOverGrpcAndHttpWithTheSameAnswers) {
  ASSERT_NO_FATAL_FAILURE(StartTrained());
  auto& [server, grpc, http] = served_;

  const std::vector<fabloc::v1::LocalizeResponse> over_grpc = Follow({grpc.get()}, walk_);
  const std::vector<fabloc::v1::LocalizeResponse> over_http = Follow({http.get()}, walk_);
  ExpectSameAnswers(over_grpc, over_http);
  // Mixing the protocols within one track changes nothing either.
  ExpectSameAnswers(over_grpc, Follow({grpc.get(), http.get()}, walk_));
  // A request without token or timestamp is a plain single-scan answer with no token.
  StatusOr<fabloc::v1::LocalizeResponse> plain = grpc->Localize(Request(walk_[0], 0, ""));
  ASSERT_TRUE(plain.ok());
  EXPECT_TRUE(plain->track_token().empty());
  EXPECT_DOUBLE_EQ(plain->location().x(), over_grpc[0].location().x());

  // The raw HTTP JSON names the fields as the OpenAPI document does.
  const testing::HttpAnswer raw = testing::HttpCall(
      server->http_base(), "POST", std::string("/v1/sites/") + kSite + ":localize",
      R"({"readings": [{"bssid": ")" + walk_[1].readings[0].bssid + R"(", "rssiDbm": -60}], "timestampMs": ")" +
          std::to_string(kStart + 3000) + R"(", "trackToken": ")" + over_grpc[0].track_token() + R"("})");
  ASSERT_EQ(raw.status, 200) << raw;
  const nlohmann::json body = nlohmann::json::parse(raw.body);
  EXPECT_FALSE(body["trackToken"].get<std::string>().empty());
}

TEST_F(TrackingTest, AlteredTruncatedAndOtherSitesTokensAreRefusedNamingTrackToken) {
  ASSERT_NO_FATAL_FAILURE(StartTrained());
  auto& [server, grpc, http] = served_;
  ASSERT_FALSE(Train(grpc.get(), "library", scans_).empty()) << server->Log();

  StatusOr<fabloc::v1::LocalizeResponse> first = grpc->Localize(Request(walk_[0], kStart, ""));
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  std::string token = first->track_token();
  std::string altered = token;
  altered[altered.size() / 2] = altered[altered.size() / 2] == 'Q' ? 'R' : 'Q';
  fabloc::v1::LocalizeRequest other_site = Request(walk_[0], kStart, "");
  other_site.set_site("library");
  StatusOr<fabloc::v1::LocalizeResponse> library = grpc->Localize(other_site);
  ASSERT_TRUE(library.ok());

  for (const std::string& bad : {altered, token.substr(0, token.size() - 4), library->track_token(),
                                 std::string("%%%not-base64%%%")}) {
    for (client::Client* client : {grpc.get(), http.get()}) {
      StatusOr<fabloc::v1::LocalizeResponse> refused = client->Localize(Request(walk_[1], kStart + 3000, bad));
      ASSERT_FALSE(refused.ok()) << client::ProtocolName(client->protocol());
      EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
      EXPECT_NE(refused.status().message().find("track_token"), std::string::npos) << refused.status().message();
    }
    const testing::HttpAnswer raw = testing::HttpCall(
        server->http_base(), "POST", std::string("/v1/sites/") + kSite + ":localize",
        RawRequest(walk_[1].readings[0].bssid, bad));
    EXPECT_EQ(raw.status, 400) << raw;
    EXPECT_EQ(raw.error_code, "INVALID_ARGUMENT");
    EXPECT_NE(raw.error_message.find("track_token"), std::string::npos) << raw;
  }
}

TEST_F(TrackingTest, ATokenCarriedAcrossARetrainStartsAFreshTrackAndSaysSo) {
  auto server = ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  auto grpc = Connect(Protocol::kGrpc, server->grpc_target());
  const std::string first_version = Train(grpc.get(), kSite, scans_);
  ASSERT_FALSE(first_version.empty()) << server->Log();
  StatusOr<fabloc::v1::LocalizeResponse> before = grpc->Localize(Request(walk_[0], kStart, ""));
  ASSERT_TRUE(before.ok());

  std::vector<LabelledScan> half(scans_.begin(), scans_.begin() + kRows / 2);
  const std::string second_version = Train(grpc.get(), kSite, half);
  ASSERT_NE(second_version, first_version);
  StatusOr<fabloc::v1::LocalizeResponse> after =
      grpc->Localize(Request(walk_[1], kStart + 3000, before->track_token()));
  ASSERT_TRUE(after.ok()) << after.status().ToString();
  ASSERT_TRUE(after->has_track_reset());
  EXPECT_EQ(after->track_reset().reason(), fabloc::v1::TrackReset::MODEL_CHANGED);
  EXPECT_NE(after->track_reset().message().find(first_version), std::string::npos);
  EXPECT_EQ(after->model_version(), second_version);
  // The answer is the scan's own on the new model, and the new token continues on it.
  StatusOr<fabloc::v1::LocalizeResponse> alone = grpc->Localize(Request(walk_[1], 0, ""));
  ASSERT_TRUE(alone.ok());
  EXPECT_DOUBLE_EQ(after->location().x(), alone->location().x());
  StatusOr<fabloc::v1::LocalizeResponse> next =
      grpc->Localize(Request(walk_[2], kStart + 6000, after->track_token()));
  ASSERT_TRUE(next.ok());
  EXPECT_FALSE(next->has_track_reset());
}

TEST_F(TrackingTest, LocalizeBatchAnswersInOrderLikeTheSingleCalls) {
  ASSERT_NO_FATAL_FAILURE(StartTrained());
  auto& [server, grpc, http] = served_;
  const std::vector<fabloc::v1::LocalizeResponse> single = Follow({grpc.get()}, walk_);

  for (client::Client* client : {grpc.get(), http.get()}) {
    fabloc::v1::LocalizeBatchRequest tracked;
    tracked.set_site(kSite);
    tracked.set_track(true);
    for (size_t k = 0; k < walk_.size(); ++k) {
      *tracked.add_scans() = Request(walk_[k], kStart + 3000 * static_cast<int64_t>(k), "");
      tracked.mutable_scans(static_cast<int>(k))->clear_site();
    }
    StatusOr<fabloc::v1::LocalizeBatchResponse> batch = client->LocalizeBatch(tracked);
    ASSERT_TRUE(batch.ok()) << batch.status().ToString();
    ExpectSameAnswers(std::vector<fabloc::v1::LocalizeResponse>(batch->answers().begin(), batch->answers().end()),
                      single);

    fabloc::v1::LocalizeBatchRequest independent;
    independent.set_site(kSite);
    for (const LabelledScan& scan : walk_) *independent.add_scans() = Request(scan, 0, "");
    StatusOr<fabloc::v1::LocalizeBatchResponse> answers = client->LocalizeBatch(independent);
    ASSERT_TRUE(answers.ok()) << answers.status().ToString();
    ASSERT_EQ(answers->answers_size(), static_cast<int>(walk_.size()));
    for (size_t k = 0; k < walk_.size(); ++k) {
      StatusOr<fabloc::v1::LocalizeResponse> alone = grpc->Localize(Request(walk_[k], 0, ""));
      ASSERT_TRUE(alone.ok());
      EXPECT_DOUBLE_EQ(answers->answers(static_cast<int>(k)).location().x(), alone->location().x()) << k;
      EXPECT_TRUE(answers->answers(static_cast<int>(k)).track_token().empty());
    }

    fabloc::v1::LocalizeBatchRequest too_many;
    too_many.set_site(kSite);
    for (int k = 0; k < 1001; ++k) *too_many.add_scans() = Request(walk_[0], 0, "");
    StatusOr<fabloc::v1::LocalizeBatchResponse> refused = client->LocalizeBatch(too_many);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find("1000"), std::string::npos);

  }
}

// With `replay`, a tracked batch is answered as a recorded log: the live answers (building, floor,
// confidence, radius, resets) with each position revised by the later scans, exactly as
// core/track_replay.h revises the live answers; `replay` without `track` is refused naming it.
TEST_F(TrackingTest, AReplayedBatchRevisesTheLiveAnswersWithTheLaterScans) {
  ASSERT_NO_FATAL_FAILURE(StartTrained());
  auto& [server, grpc, http] = served_;
  const std::vector<fabloc::v1::LocalizeResponse> live = Follow({grpc.get()}, walk_);
  ASSERT_EQ(live.size(), walk_.size());
  std::vector<ReplayedScan> expected;
  for (size_t k = 0; k < live.size(); ++k) {
    const fabloc::v1::Location& at = live[k].location();
    expected.push_back(ReplayedScan{Location{at.building(), at.floor(), at.x(), at.y()}, live[k].accuracy_m(),
                                    kStart + 3000 * static_cast<int64_t>(k), k == 0 || live[k].has_track_reset()});
  }
  ReplayTrack(&expected);
  size_t moved = 0;
  for (size_t k = 0; k < live.size(); ++k) {
    moved += std::hypot(expected[k].location.x - live[k].location().x(), expected[k].location.y - live[k].location().y()) > 1e-6;
  }
  ASSERT_GT(moved, 0u) << "the replay moved no answer of this walk: the test could not tell it from the live answers";

  fabloc::v1::LocalizeBatchRequest replayed;
  replayed.set_site(kSite);
  replayed.set_track(true);
  replayed.set_replay(true);
  for (size_t k = 0; k < walk_.size(); ++k) {
    *replayed.add_scans() = Request(walk_[k], kStart + 3000 * static_cast<int64_t>(k), "");
  }
  for (client::Client* client : {grpc.get(), http.get()}) {
    const char* protocol = client::ProtocolName(client->protocol());
    StatusOr<fabloc::v1::LocalizeBatchResponse> batch = client->LocalizeBatch(replayed);
    ASSERT_TRUE(batch.ok()) << protocol << ": " << batch.status().ToString();
    ASSERT_EQ(batch->answers_size(), static_cast<int>(live.size())) << protocol;
    for (size_t k = 0; k < live.size(); ++k) {
      const fabloc::v1::LocalizeResponse& answer = batch->answers(static_cast<int>(k));
      EXPECT_EQ(answer.location().building(), live[k].location().building()) << protocol << " scan " << k;
      EXPECT_EQ(answer.location().floor(), live[k].location().floor()) << protocol << " scan " << k;
      EXPECT_DOUBLE_EQ(answer.confidence(), live[k].confidence()) << protocol << " scan " << k;
      EXPECT_DOUBLE_EQ(answer.accuracy_m(), live[k].accuracy_m()) << protocol << " scan " << k;
      EXPECT_FALSE(answer.track_token().empty()) << protocol << " scan " << k;
      EXPECT_EQ(answer.has_track_reset(), live[k].has_track_reset()) << protocol << " scan " << k;
      EXPECT_DOUBLE_EQ(answer.location().x(), expected[k].location.x) << protocol << " scan " << k;
      EXPECT_DOUBLE_EQ(answer.location().y(), expected[k].location.y) << protocol << " scan " << k;
    }

    fabloc::v1::LocalizeBatchRequest untracked = replayed;
    untracked.set_track(false);
    StatusOr<fabloc::v1::LocalizeBatchResponse> refused = client->LocalizeBatch(untracked);
    ASSERT_FALSE(refused.ok()) << protocol;
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument) << protocol;
    EXPECT_EQ(refused.status().message().rfind("replay: ", 0), 0u) << protocol << ": " << refused.status().message();
  }

  // The HTTP JSON field is `replay`, refused with a 400 and a JSON error body without `track`.
  nlohmann::json body = {{"replay", true}, {"scans", nlohmann::json::array()}};
  nlohmann::json readings = nlohmann::json::array();
  for (const Reading& r : walk_[0].readings) readings.push_back({{"bssid", r.bssid}, {"rssiDbm", r.rssi_dbm}});
  body["scans"].push_back({{"readings", readings}});
  const testing::HttpAnswer raw = testing::HttpCall(server->http_base(), "POST",
                                                    std::string("/v1/sites/") + kSite + ":localizeBatch", body.dump());
  ASSERT_EQ(raw.status, 400) << raw;
  EXPECT_NE(nlohmann::json::parse(raw.body)["error"]["message"].get<std::string>().find("replay"), std::string::npos)
      << raw.body;
}

// A scan that cannot be answered (only unknown access points; a reading out of range) gets an
// empty answer and its error by index; the other scans are answered as without it, and a track
// goes on across it from the last answered scan.
TEST_F(TrackingTest, ABatchAnswersEveryScanAndListsTheScansThatFailedAlone) {
  ASSERT_NO_FATAL_FAILURE(StartTrained());
  auto& [server, grpc, http] = served_;
  const std::vector<fabloc::v1::LocalizeResponse> single = Follow({grpc.get()}, walk_);
  LabelledScan unknown;
  unknown.readings = {Reading{"aa:bb:cc:dd:ee:01", -60.0}, Reading{"aa:bb:cc:dd:ee:02", -72.0}};
  const int kUnknownAt = 3, kOutOfRangeAt = 7;

  for (client::Client* client : {grpc.get(), http.get()}) {
    const char* protocol = client::ProtocolName(client->protocol());
    fabloc::v1::LocalizeBatchRequest tracked;
    tracked.set_site(kSite);
    tracked.set_track(true);
    std::vector<int> walk_index;  // the walk's scan in each slot, -1 for the failing ones
    for (size_t k = 0; k < walk_.size(); ++k) {
      const int64_t at = kStart + 3000 * static_cast<int64_t>(k);
      if (tracked.scans_size() == kUnknownAt) {
        *tracked.add_scans() = Request(unknown, at - 1500, "");
        walk_index.push_back(-1);
      }
      if (tracked.scans_size() == kOutOfRangeAt) {
        *tracked.add_scans() = Request(walk_[k], at - 1000, "");
        tracked.mutable_scans(kOutOfRangeAt)->mutable_readings(0)->set_rssi_dbm(5000);
        walk_index.push_back(-1);
      }
      *tracked.add_scans() = Request(walk_[k], at, "");
      walk_index.push_back(static_cast<int>(k));
    }
    StatusOr<fabloc::v1::LocalizeBatchResponse> batch = client->LocalizeBatch(tracked);
    ASSERT_TRUE(batch.ok()) << protocol << ": " << batch.status().ToString();
    ASSERT_EQ(batch->answers_size(), tracked.scans_size()) << protocol;
    ASSERT_EQ(batch->errors_size(), 2) << protocol;
    EXPECT_EQ(batch->errors(0).index(), kUnknownAt);
    EXPECT_EQ(batch->errors(0).code(), "NOT_FOUND");
    EXPECT_EQ(batch->errors(0).reason(), "NO_KNOWN_ACCESS_POINT");
    EXPECT_NE(batch->errors(0).message().find("scans[3]"), std::string::npos) << batch->errors(0).message();
    EXPECT_EQ(batch->errors(1).index(), kOutOfRangeAt);
    EXPECT_EQ(batch->errors(1).code(), "INVALID_ARGUMENT");
    EXPECT_EQ(batch->errors(1).reason(), "INVALID_ARGUMENT");
    EXPECT_EQ(batch->errors(1).message().rfind("scans[7]: readings[0]", 0), 0u) << batch->errors(1).message();
    EXPECT_NE(batch->errors(1).message().find("rssi_dbm"), std::string::npos) << batch->errors(1).message();
    std::vector<fabloc::v1::LocalizeResponse> answered;
    for (int slot = 0; slot < batch->answers_size(); ++slot) {
      if (walk_index[static_cast<size_t>(slot)] < 0) {
        EXPECT_EQ(batch->answers(slot).ByteSizeLong(), 0u) << protocol << ": slot " << slot << " is not empty";
      } else {
        answered.push_back(batch->answers(slot));
      }
    }
    ExpectSameAnswers(answered, single);

    // Independent scans spread over the pool list their failures in index order too.
    fabloc::v1::LocalizeBatchRequest independent;
    independent.set_site(kSite);
    std::vector<int> failing;
    for (int k = 0; k < 40; ++k) {
      if (k % 7 == 2) {
        failing.push_back(k);
        *independent.add_scans() = Request(unknown, 0, "");
      } else {
        *independent.add_scans() = Request(walk_[static_cast<size_t>(k) % walk_.size()], 0, "");
      }
    }
    StatusOr<fabloc::v1::LocalizeBatchResponse> answers = client->LocalizeBatch(independent);
    ASSERT_TRUE(answers.ok()) << protocol << ": " << answers.status().ToString();
    ASSERT_EQ(answers->answers_size(), 40);
    std::vector<int> listed;
    for (const fabloc::v1::ScanError& e : answers->errors()) listed.push_back(e.index());
    EXPECT_EQ(listed, failing) << protocol;
    for (int k = 0; k < 40; ++k) {
      if (std::find(failing.begin(), failing.end(), k) != failing.end()) continue;
      EXPECT_TRUE(answers->answers(k).has_location()) << protocol << ": scan " << k;
      EXPECT_TRUE(answers->answers(k).track_token().empty());
    }

    // The first scan's token is the whole track's: refusing it refuses the call.
    std::string altered = single[0].track_token();
    altered[altered.size() / 2] = altered[altered.size() / 2] == 'Q' ? 'R' : 'Q';
    fabloc::v1::LocalizeBatchRequest bad_token = tracked;
    bad_token.mutable_scans(0)->set_track_token(altered);
    StatusOr<fabloc::v1::LocalizeBatchResponse> refused = client->LocalizeBatch(bad_token);
    ASSERT_FALSE(refused.ok()) << protocol;
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find("scans[0]: track_token"), std::string::npos)
        << refused.status().message();
  }

  // The HTTP JSON: an empty answer (no location, every field at its default) in the failed slot,
  // the error by index with code and reason.
  nlohmann::json body = {{"track", true}, {"scans", nlohmann::json::array()}};
  for (const LabelledScan* scan : {&walk_[0], &unknown, &walk_[1]}) {
    nlohmann::json readings = nlohmann::json::array();
    for (const Reading& r : scan->readings) readings.push_back({{"bssid", r.bssid}, {"rssiDbm", r.rssi_dbm}});
    body["scans"].push_back({{"readings", readings}});
  }
  const testing::HttpAnswer raw = testing::HttpCall(server->http_base(), "POST",
                                                    std::string("/v1/sites/") + kSite + ":localizeBatch", body.dump());
  ASSERT_EQ(raw.status, 200) << raw;
  const nlohmann::json answer = nlohmann::json::parse(raw.body);
  ASSERT_EQ(answer["answers"].size(), 3u) << raw.body;
  EXPECT_TRUE(answer["answers"][0].contains("location"));
  EXPECT_FALSE(answer["answers"][1].contains("location")) << raw.body;
  EXPECT_EQ(answer["answers"][1]["site"], "") << raw.body;
  EXPECT_EQ(answer["answers"][1]["trackToken"], "") << raw.body;
  EXPECT_FALSE(answer["answers"][2]["trackToken"].get<std::string>().empty());
  ASSERT_EQ(answer["errors"].size(), 1u) << raw.body;
  EXPECT_EQ(answer["errors"][0]["index"], 1);
  EXPECT_EQ(answer["errors"][0]["code"], "NOT_FOUND");
  EXPECT_EQ(answer["errors"][0]["reason"], "NO_KNOWN_ACCESS_POINT");
  EXPECT_NE(answer["errors"][0]["message"].get<std::string>().find("scans[1]"), std::string::npos);
}

TEST_F(TrackingTest, TwoReplicasBehindNginxAnswerAlternateScansLikeOneReplica) {
  testing::ScopedTempDir models("fabloc-tracking-models");
  std::unique_ptr<testing::BalancedReplicas> balanced = testing::StartBalancedReplicas(models.path());
  ASSERT_NE(balanced, nullptr);
  const std::vector<std::unique_ptr<ServerProcess>>& replicas = balanced->replicas;
  const std::unique_ptr<testing::NginxBalancer>& nginx = balanced->nginx;
  auto through_nginx = Connect(Protocol::kGrpc, nginx->grpc_address());
  const std::string version = Train(through_nginx.get(), kSite, scans_);
  ASSERT_FALSE(version.empty()) << nginx->ErrorLog();

  std::vector<std::unique_ptr<client::Client>> direct;
  for (const auto& replica : replicas) direct.push_back(Connect(Protocol::kHttp, "127.0.0.1:" + std::to_string(replica->http_port())));
  for (size_t i = 0; i < direct.size(); ++i) {
    EXPECT_TRUE(testing::WaitFor([&] {
      StatusOr<fabloc::v1::Site> site = direct[i]->GetSite(kSite);
      return site.ok() && site->model_version() == version;
    })) << "replica " << i << " never served " << version << "\n" << replicas[i]->Log();
  }

  const std::vector<fabloc::v1::LocalizeResponse> one = Follow({direct[0].get()}, walk_);
  ExpectSameAnswers(Follow({direct[0].get(), direct[1].get()}, walk_), one);
  ExpectSameAnswers(Follow({direct[1].get(), direct[0].get()}, walk_), one);
  auto http_nginx = Connect(Protocol::kHttp, nginx->http_address());
  ExpectSameAnswers(Follow({through_nginx.get(), http_nginx.get()}, walk_), one);
}

}  // namespace
}  // namespace fabloc::server
