// Scale-out for real: two fabloc-server processes share one model directory behind nginx (the
// shipped deploy/nginx/fabloc.conf, on loopback). A site retrained through the balancer is served
// by both replicas within seconds, while clients keep localizing through the balancer and on each
// replica directly, and not one of their requests fails.
#include <atomic>
#include <fstream>
#include <iterator>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "client/client.h"
#include "tests/testing/http_call.h"
#include "tests/testing/nginx_balancer.h"
#include "tests/testing/server_process.h"
#include "tests/testing/uji_subset.h"

namespace fabloc::server {
namespace {

using client::Protocol;
using testing::ServerProcess;

constexpr char kSite[] = "campus";
constexpr size_t kRows = 300;

std::unique_ptr<client::Client> Connect(Protocol protocol, const std::string& address) {
  client::ClientOptions options;
  options.address = address;
  options.timeout = std::chrono::seconds(30);
  StatusOr<std::unique_ptr<client::Client>> made = client::NewClient(protocol, options);
  EXPECT_TRUE(made.ok()) << made.status().ToString();
  return made.ok() ? std::move(made).value() : nullptr;
}

// The model version `address` answers a localize with, or "" on any error.
std::string ServedVersion(client::Client* client, const fabloc::v1::LocalizeRequest& request) {
  StatusOr<fabloc::v1::LocalizeResponse> answer = client->Localize(request);
  return answer.ok() ? answer->model_version() : "";
}

// One client localizing in a loop until stopped, keeping count of failures and of the versions it
// saw. Thread-safe to read once Join() returned.
class LoadClient {
 public:
  LoadClient(std::string name, std::unique_ptr<client::Client> client,
             fabloc::v1::LocalizeRequest request, bool single_replica)
      : name_(std::move(name)), client_(std::move(client)), request_(std::move(request)),
        single_replica_(single_replica) {}

  void Start() {
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        StatusOr<fabloc::v1::LocalizeResponse> answer = client_->Localize(request_);
        std::lock_guard<std::mutex> lock(mu_);
        ++requests_;
        if (!answer.ok()) {
          if (failures_++ == 0) first_failure_ = answer.status().ToString();
          continue;
        }
        const std::string& version = answer->model_version();
        // One replica never goes back to an older model once it served a newer one.
        if (single_replica_ && !last_version_.empty() && version < last_version_) {
          if (regressions_++ == 0) first_regression_ = last_version_ + " -> " + version;
        }
        last_version_ = version;
      }
    });
  }
  void Stop() { stop_.store(true); }
  void Join() {
    if (thread_.joinable()) thread_.join();
  }
  int requests() {
    std::lock_guard<std::mutex> lock(mu_);
    return requests_;
  }
  std::string last_version() {
    std::lock_guard<std::mutex> lock(mu_);
    return last_version_;
  }

  void ExpectClean() {
    std::lock_guard<std::mutex> lock(mu_);
    EXPECT_GT(requests_, 0) << name_;
    EXPECT_EQ(failures_, 0) << name_ << ": " << failures_ << " of " << requests_
                            << " requests failed; first: " << first_failure_;
    EXPECT_EQ(regressions_, 0) << name_ << ": version went back: " << first_regression_;
  }

 private:
  const std::string name_;
  const std::unique_ptr<client::Client> client_;
  const fabloc::v1::LocalizeRequest request_;
  const bool single_replica_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mu_;
  int requests_ = 0;        // guarded by mu_
  int failures_ = 0;        // guarded by mu_
  int regressions_ = 0;     // guarded by mu_
  std::string first_failure_, first_regression_, last_version_;  // guarded by mu_
};

TEST(ReplicasTest, RetrainThroughTheBalancerReachesBothReplicasWithoutFailedRequests) {
  testing::ScopedTempDir work("fabloc-replicas");
  const std::string model_dir = work.path() + "/models";
  const std::string first_csv = work.path() + "/first.csv";
  const std::string second_csv = work.path() + "/second.csv";
  ASSERT_TRUE(testing::WriteUjiSubset(first_csv, kRows));
  ASSERT_TRUE(testing::WriteUjiSubset(second_csv, kRows, /*skip=*/kRows));
  const std::vector<LabelledScan> second_scans = testing::ReadScans(second_csv);
  ASSERT_EQ(second_scans.size(), kRows);

  std::unique_ptr<testing::BalancedReplicas> balanced = testing::StartBalancedReplicas(model_dir);
  ASSERT_NE(balanced, nullptr);
  const std::vector<std::unique_ptr<ServerProcess>>& replicas = balanced->replicas;
  const std::unique_ptr<testing::NginxBalancer>& nginx = balanced->nginx;

  // First model: a CSV upload over HTTP through the balancer.
  std::ifstream csv_in(first_csv);
  const std::string csv((std::istreambuf_iterator<char>(csv_in)), std::istreambuf_iterator<char>());
  testing::HttpCallOptions csv_call;
  csv_call.content_type = "text/csv";
  const testing::HttpAnswer trained = testing::HttpCall(
      "http://" + nginx->http_address(), "POST",
      std::string("/v1/sites/") + kSite + ":train?pzge=" + std::to_string(testing::kTestPzge) +
          "&pzgne=" + std::to_string(testing::kTestPzgne),
      csv, csv_call);
  ASSERT_EQ(trained.status, 200) << trained << "\nnginx: " << nginx->ErrorLog();
  const std::string first_version =
      nlohmann::json::parse(trained.body)["site"]["modelVersion"].get<std::string>();
  ASSERT_FALSE(first_version.empty());

  fabloc::v1::LocalizeRequest request;
  request.set_site(kSite);
  for (const Reading& reading : second_scans[0].readings) {
    fabloc::v1::Reading* r = request.add_readings();
    r->set_bssid(reading.bssid);
    r->set_rssi_dbm(reading.rssi_dbm);
  }

  std::vector<std::unique_ptr<client::Client>> direct;
  for (const auto& replica : replicas) direct.push_back(Connect(Protocol::kGrpc, replica->grpc_target()));
  for (size_t i = 0; i < direct.size(); ++i) {
    EXPECT_TRUE(testing::WaitFor([&] { return ServedVersion(direct[i].get(), request) == first_version; }))
        << "replica " << i << " never served " << first_version << "\n" << replicas[i]->Log();
  }

  std::vector<std::unique_ptr<LoadClient>> load;
  load.push_back(std::make_unique<LoadClient>(
      "gRPC via nginx", Connect(Protocol::kGrpc, nginx->grpc_address()), request, false));
  load.push_back(std::make_unique<LoadClient>(
      "HTTP via nginx", Connect(Protocol::kHttp, nginx->http_address()), request, false));
  for (size_t i = 0; i < replicas.size(); ++i) {
    load.push_back(std::make_unique<LoadClient>(
        "replica " + std::to_string(i) + " direct",
        Connect(Protocol::kHttp, "127.0.0.1:" + std::to_string(replicas[i]->http_port())), request,
        true));
  }
  for (auto& client : load) client->Start();
  ASSERT_TRUE(testing::WaitFor([&] {
    for (auto& client : load) {
      if (client->requests() < 5) return false;
    }
    return true;
  }));

  // Retrain: a gRPC stream through the balancer, on a different slice of the data.
  std::unique_ptr<client::Client> trainer = Connect(Protocol::kGrpc, nginx->grpc_address());
  client::TrainCall call;
  call.site = kSite;
  call.batch_size = 50;  // several stream messages through nginx
  call.options.set_pzge(testing::kTestPzge);
  call.options.set_pzgne(testing::kTestPzgne);
  StatusOr<fabloc::v1::TrainResponse> retrained = trainer->Train(call, second_scans);
  ASSERT_TRUE(retrained.ok()) << retrained.status().ToString() << "\nnginx: " << nginx->ErrorLog();
  const std::string second_version = retrained->site().model_version();
  EXPECT_EQ(retrained->scans(), kRows);
  ASSERT_NE(second_version, first_version);

  // Both replicas, asked directly, serve the new model (the one that did not train it finds it in
  // the shared directory).
  for (size_t i = 0; i < direct.size(); ++i) {
    EXPECT_TRUE(testing::WaitFor([&] { return ServedVersion(direct[i].get(), request) == second_version; }))
        << "replica " << i << " never served " << second_version << "\n" << replicas[i]->Log();
    StatusOr<fabloc::v1::Site> site = direct[i]->GetSite(kSite);
    ASSERT_TRUE(site.ok()) << site.status().ToString();
    EXPECT_EQ(site->model_version(), second_version);
  }
  // Every load client sees the new model too, then keeps going a little.
  for (auto& client : load) {
    EXPECT_TRUE(testing::WaitFor([&] { return client->last_version() == second_version; }));
  }
  std::vector<int> seen;
  for (auto& client : load) seen.push_back(client->requests());
  EXPECT_TRUE(testing::WaitFor([&] {
    for (size_t i = 0; i < load.size(); ++i) {
      if (load[i]->requests() < seen[i] + 5) return false;
    }
    return true;
  }));
  for (auto& client : load) client->Stop();
  for (auto& client : load) client->Join();
  for (auto& client : load) client->ExpectClean();
}

}  // namespace
}  // namespace fabloc::server
