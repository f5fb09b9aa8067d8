// A gRPC client the project did not write talks to the real server: Debian's python3-grpcio
// running tests/foreign/grpc_python_client.py, with stubs generated from proto/ at test time. The
// script checks health, reflection, Train (client stream), ListSites, GetSite, Localize,
// DeleteSite and error codes; this test checks its verdict and that it got the same answer our
// own C++ client gets from the same training data.
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/client.h"
#include "tests/testing/run_command.h"
#include "tests/testing/server_process.h"
#include "tests/testing/uji_subset.h"

namespace fabloc::server {
namespace {

// Debian's python3, where python3-grpcio lives (a python3 earlier in $PATH, e.g. pyenv's, may
// lack it). $FABLOC_PYTHON overrides.
std::string Python() {
  const char* python = std::getenv("FABLOC_PYTHON");
  return python != nullptr && *python != '\0' ? python : "/usr/bin/python3";
}

TEST(ForeignClientTest, PythonGrpcioClientUsesEveryRpcHealthAndReflection) {
  testing::ScopedTempDir work("fabloc-foreign");
  const std::string csv = work.path() + "/site.csv";
  ASSERT_TRUE(testing::WriteUjiSubset(csv, 300));
  std::unique_ptr<testing::ServerProcess> server = testing::ServerProcess::Start({});
  ASSERT_NE(server, nullptr);

  const std::string source = FABLOC_SOURCE_DIR;
  const testing::CommandResult run = testing::RunCommand(
      {Python(), source + "/tests/foreign/grpc_python_client.py", "--target",
       server->grpc_target(), "--proto-dir", source + "/proto", "--work-dir", work.path(), "--csv",
       csv, "--site", "python-site", "--pzge", std::to_string(testing::kTestPzge), "--pzgne",
       std::to_string(testing::kTestPzgne)});
  ASSERT_EQ(run.exit_code, 0) << run << "\nserver log:\n" << server->Log();
  const nlohmann::json seen = nlohmann::json::parse(run.out, nullptr, false);
  ASSERT_TRUE(seen.is_object()) << run;
  EXPECT_EQ(seen["health"], "SERVING");
  EXPECT_EQ(seen["trained"]["scans"], 300);
  EXPECT_TRUE(seen["deleted"].get<bool>());
  EXPECT_NE(seen["errors"]["unknown_site"].get<std::string>().find("no-such-site"),
            std::string::npos);

  // The same data and options through our client: the same model, so the same answer.
  client::ClientOptions options;
  options.address = server->grpc_target();
  StatusOr<std::unique_ptr<client::Client>> ours = client::NewClient(client::Protocol::kGrpc, options);
  ASSERT_TRUE(ours.ok()) << ours.status().ToString();
  const std::vector<LabelledScan> scans = testing::ReadScans(csv);
  ASSERT_FALSE(scans.empty());
  client::TrainCall call;
  call.site = "cpp-site";
  call.options.set_pzge(testing::kTestPzge);
  call.options.set_pzgne(testing::kTestPzgne);
  StatusOr<fabloc::v1::TrainResponse> trained = (*ours)->Train(call, scans);
  ASSERT_TRUE(trained.ok()) << trained.status().ToString();
  EXPECT_EQ(trained->site().places(), seen["trained"]["places"]);

  fabloc::v1::LocalizeRequest request;
  request.set_site("cpp-site");
  request.set_top_k(3);
  for (const Reading& reading : scans[0].readings) {
    fabloc::v1::Reading* r = request.add_readings();
    r->set_bssid(reading.bssid);
    r->set_rssi_dbm(reading.rssi_dbm);
  }
  StatusOr<fabloc::v1::LocalizeResponse> answer = (*ours)->Localize(request);
  ASSERT_TRUE(answer.ok()) << answer.status().ToString();
  const nlohmann::json& theirs = seen["localize"];
  EXPECT_EQ(answer->location().building(), theirs["building"]);
  EXPECT_EQ(answer->location().floor(), theirs["floor"]);
  EXPECT_DOUBLE_EQ(answer->location().x(), theirs["x"].get<double>());
  EXPECT_DOUBLE_EQ(answer->location().y(), theirs["y"].get<double>());
  EXPECT_DOUBLE_EQ(answer->confidence(), theirs["confidence"].get<double>());
  std::vector<uint32_t> place_ids;
  for (const fabloc::v1::PlaceMatch& match : answer->matches()) place_ids.push_back(match.place_id());
  EXPECT_EQ(place_ids, theirs["place_ids"].get<std::vector<uint32_t>>());
}

}  // namespace
}  // namespace fabloc::server
