// Readiness of the real server while sites retrain: /readyz and the gRPC health service stay
// SERVING for the whole retrain (the old model answers meanwhile, then the new one), so a load
// balancer never pulls a replica because it is learning; nor does a new site's first training. Per-site failures are reported by
// crash_safety_test.cc (a site whose files are all corrupt shows FAILED in /readyz).
#include <grpcpp/grpcpp.h>

#include <atomic>
#include <set>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/client.h"
#include "client/proto_convert.h"
#include "tests/testing/grpc_health.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_clients.h"
#include "tests/testing/server_process.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

using testing::HealthStatus;

constexpr char kSite[] = "campus";

std::unique_ptr<client::Client> Grpc(const testing::ServerProcess& server) {
  return testing::ClientFor(server);
}

// A few hundred scans: tuning PzGe/PzGne on them is long enough to probe many times during it.
std::vector<LabelledScan> SiteScans() {
  return testing::MakeSyntheticSite({.buildings = 2, .floors = 3, .aps_per_floor = 12,
                                     .locations_per_floor = 20, .scans_per_location = 5,
                                     .users = 4, .seed = 9});
}

// A quick training of `site` with the detector fixed (no tuning).
client::TrainCall FixedDetectorTraining(const std::string& site) {
  client::TrainCall call;
  call.site = site;
  call.options.set_pzge(0.3135);
  call.options.set_pzgne(0.0004);
  return call;
}

// What the probes saw during a retrain.
struct Probes {
  int rounds = 0;
  int while_retraining = 0;  // rounds in which GetSite said the site was retraining
  std::vector<std::string> failures;
  std::set<std::string> versions;  // model versions that answered localize calls
};

TEST(ReadinessTest, ReadyzAndGrpcHealthStayServingWhileASiteRetrains) {
  testing::ServerProcessOptions options;
  options.args = {"--threads", "2"};
  auto server = testing::ServerProcess::Start(options);
  ASSERT_NE(server, nullptr);
  const std::vector<LabelledScan> scans = SiteScans();
  ASSERT_TRUE(Grpc(*server)->Train(FixedDetectorTraining(kSite), scans).ok()) << server->Log();

  v1::LocalizeRequest request;
  request.set_site(kSite);
  for (const Reading& r : scans[17].readings) client::ToProto(r, request.add_readings());

  client::TrainCall tuned;
  tuned.site = kSite;
  tuned.options.set_tune(true);
  tuned.options.set_seed(4);
  std::atomic<bool> done{false};
  Status retrained;
  std::thread trainer([&] {
    retrained = Grpc(*server)->Train(tuned, scans).status();
    done.store(true);
  });

  auto channel = grpc::CreateChannel(server->grpc_target(), grpc::InsecureChannelCredentials());
  auto client = Grpc(*server);
  Probes probes;
  while (!done.load()) {
    ++probes.rounds;
    auto site = client->GetSite(kSite);
    const bool retraining = site.ok() && site->retraining();
    const testing::HttpAnswer ready = testing::HttpCall(server->http_base(), "GET", "/readyz");
    if (ready.status != 200) probes.failures.push_back("/readyz " + std::to_string(ready.status) + " " + ready.body);
    if (testing::GrpcHealthCheck(channel) != HealthStatus::kServing) probes.failures.push_back("health ''");
    if (testing::GrpcHealthCheck(channel, "fabloc.v1.Localizer") != HealthStatus::kServing) {
      probes.failures.push_back("health fabloc.v1.Localizer");
    }
    auto answer = client->Localize(request);
    if (!answer.ok()) {
      probes.failures.push_back("localize: " + answer.status().ToString());
    } else {
      probes.versions.insert(answer->model_version());
    }
    if (retraining) {
      ++probes.while_retraining;
      const nlohmann::json body = nlohmann::json::parse(ready.body, nullptr, false);
      const bool listed = body.is_object() && body["sites"].is_array() && body["sites"].size() == 1 &&
                          body["sites"][0]["state"] == "SERVING";
      if (!listed) probes.failures.push_back("/readyz body during the retrain: " + ready.body);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  trainer.join();
  RecordProperty("probe_rounds", probes.rounds);
  RecordProperty("probe_rounds_while_retraining", probes.while_retraining);
  ASSERT_TRUE(retrained.ok()) << retrained.ToString() << "\n" << server->Log();
  EXPECT_THAT(probes.failures, ::testing::IsEmpty());
  EXPECT_GT(probes.while_retraining, 0) << "the probes never saw the retrain (" << probes.rounds
                                        << " rounds)";
  EXPECT_TRUE(probes.versions.count("000001") || probes.versions.empty());
  auto after = client->Localize(request);
  ASSERT_TRUE(after.ok());
  EXPECT_NE(after->model_version(), "000001") << "the retrained model serves once it is stored";
  EXPECT_EQ(testing::HttpCall(server->http_base(), "GET", "/readyz").status, 200);
}

// A new site's first training, asked for through the API, must not pull a replica that serves
// every other site out of the balancer: /readyz stays 200 and lists the new site as TRAINING.
TEST(ReadinessTest, ReadyzStaysReadyWhileANewSiteTrainsForTheFirstTime) {
  auto server = testing::ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  const std::vector<LabelledScan> scans = SiteScans();
  ASSERT_TRUE(Grpc(*server)->Train(FixedDetectorTraining(kSite), scans).ok()) << server->Log();

  client::TrainCall fresh;
  fresh.site = "annex";
  fresh.options.set_tune(true);  // tuning: long enough to probe during it
  std::atomic<bool> done{false};
  Status trained;
  std::thread trainer([&] {
    trained = Grpc(*server)->Train(fresh, scans).status();
    done.store(true);
  });
  int probes_while_training = 0;
  std::vector<std::string> failures;
  while (!done.load()) {
    const testing::HttpAnswer ready = testing::HttpCall(server->http_base(), "GET", "/readyz");
    if (ready.status != 200) failures.push_back(std::to_string(ready.status) + " " + ready.body);
    const nlohmann::json body = nlohmann::json::parse(ready.body, nullptr, false);
    if (body.is_object() && body["sites"].is_array()) {
      for (const auto& site : body["sites"]) {
        if (site["name"] == "annex" && site["state"] == "TRAINING") ++probes_while_training;
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  trainer.join();
  ASSERT_TRUE(trained.ok()) << trained.ToString() << "\n" << server->Log();
  EXPECT_THAT(failures, ::testing::IsEmpty());
  EXPECT_GT(probes_while_training, 0) << "the probes never saw the first training";
  EXPECT_EQ(testing::HttpCall(server->http_base(), "GET", "/readyz").status, 200);
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

}  // namespace
}  // namespace fabloc
