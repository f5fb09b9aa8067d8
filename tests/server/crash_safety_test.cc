// Crash safety of the stored models, with the real server and real SIGKILLs.
//
// A server is killed again and again, at delays spread over a retrain (upload, training, saving).
// Whatever the moment, every version file in the directory is complete, and on restart the newest
// of them serves and answers exactly as that file's model does: the previous good version, or
// the new complete one. Separately, truncated, bit-flipped and empty model files are refused at
// start (and when they appear later) with a log line naming the file; an older good version of the
// site serves, other sites are not affected, and a site with no good file is reported FAILED.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/client.h"
#include "client/proto_convert.h"
#include "core/site_model.h"
#include "server/proto_convert.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_process.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr char kSite[] = "campus";

std::vector<LabelledScan> Scans(uint64_t seed) {
  return testing::MakeSyntheticSite({.buildings = 2, .floors = 3, .aps_per_floor = 8,
                                     .locations_per_floor = 8, .scans_per_location = 3,
                                     .users = 3, .seed = seed});
}

std::unique_ptr<testing::ServerProcess> StartOn(const std::string& model_dir,
                                                std::vector<std::string> args = {}) {
  testing::ServerProcessOptions options;
  options.model_dir = model_dir;
  options.args = {"--threads", "2", "--watch-interval-ms", "200"};
  options.args.insert(options.args.end(), args.begin(), args.end());
  return testing::ServerProcess::Start(options);
}

std::unique_ptr<client::Client> Grpc(const testing::ServerProcess& server) {
  client::ClientOptions options;
  options.address = server.grpc_target();
  options.timeout = std::chrono::seconds(60);
  options.train_timeout = std::chrono::minutes(10);
  auto c = client::NewClient(client::Protocol::kGrpc, options);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? std::move(c).value() : nullptr;
}

Status Train(const testing::ServerProcess& server, const std::string& site,
             const std::vector<LabelledScan>& scans, uint64_t seed) {
  client::TrainCall call;
  call.site = site;
  call.options.set_pzge(0.3135);
  call.options.set_pzgne(0.0004);
  call.options.set_seed(seed);
  call.batch_size = 50;
  return Grpc(server)->Train(call, scans).status();
}

v1::LocalizeRequest Reference(const std::string& site, const std::vector<LabelledScan>& scans) {
  v1::LocalizeRequest request;
  request.set_site(site);
  request.set_top_k(3);
  for (const Reading& r : scans[10].readings) client::ToProto(r, request.add_readings());
  return request;
}

// What the model stored in `path` answers to `request`, as the server would send it.
std::string LocalAnswer(const std::string& path, const v1::LocalizeRequest& request) {
  auto model = LoadModelFile(path);
  if (!model.ok()) return "cannot load " + path + ": " + model.status().ToString();
  auto readings = server::ReadingsFromProto(request.readings(), "", false);
  auto options = server::LocalizeOptionsFromProto(request);
  auto result = (*model)->Localize(*readings, *options);
  if (!result.ok()) return result.status().ToString();
  v1::LocalizeResponse response;
  server::LocalizeResultToProto(*result, &response);
  return response.SerializeAsString();
}

// The version files of `site` ("000003.fabloc" ...), oldest first; temporary files are not versions.
std::vector<std::string> VersionFiles(const std::string& dir, const std::string& site) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(fs::path(dir) / site, ec)) {
    const std::string name = entry.path().filename().string();
    if (name[0] != '.' && name.size() > 7 && name.ends_with(".fabloc")) out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string VersionOf(const std::string& path) { return fs::path(path).stem().string(); }

// The answer the server gives now, serialized, with the version that gave it.
std::pair<std::string, std::string> ServedAnswer(const testing::ServerProcess& server,
                                                 const v1::LocalizeRequest& request) {
  auto answer = Grpc(server)->Localize(request);
  if (!answer.ok()) return {"", answer.status().ToString()};
  v1::LocalizeResponse copy = *answer;
  const std::string version = copy.model_version();
  copy.clear_site();
  copy.clear_model_version();
  return {version, copy.SerializeAsString()};
}

TEST(CrashSafetyTest, SigkillDuringRetrainLeavesThePreviousOrTheNewCompleteModel) {
  testing::ScopedTempDir dir("fabloc-crash");
  const std::vector<LabelledScan> scans = Scans(21);
  const v1::LocalizeRequest request = Reference(kSite, scans);
  {
    auto server = StartOn(dir.path());
    ASSERT_NE(server, nullptr);
    ASSERT_TRUE(Train(*server, kSite, scans, 1).ok()) << server->Log();
    EXPECT_EQ(server->Stop(), 0);
  }
  // One complete retrain sets the scale of the kill delays (nothing is asserted about its speed).
  std::chrono::steady_clock::duration retrain{};
  constexpr int kRounds = 9;
  int interrupted = 0;
  for (int round = 0; round < kRounds; ++round) {
    SCOPED_TRACE("round " + std::to_string(round));
    const size_t versions_before = VersionFiles(dir.path(), kSite).size();
    {
      auto server = StartOn(dir.path());
      ASSERT_NE(server, nullptr);
      const auto start = std::chrono::steady_clock::now();
      Status trained;
      std::thread trainer([&] { trained = Train(*server, kSite, scans, 100 + round); });
      if (round == 0) {
        trainer.join();
        ASSERT_TRUE(trained.ok()) << trained.ToString();
        retrain = std::chrono::steady_clock::now() - start;
        server->Kill();  // even after a finished save, a SIGKILL must lose nothing
      } else {
        // 0.25 .. 1.25 of a retrain: during the upload, the training, and around the save.
        const double fraction = 0.25 + 1.0 * (round - 1) / (kRounds - 2);
        std::this_thread::sleep_until(start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                  retrain * fraction));
        server->Kill();
        trainer.join();
        if (!trained.ok()) ++interrupted;
      }
    }
    // Every version file is complete: a version appears whole or not at all.
    const std::vector<std::string> files = VersionFiles(dir.path(), kSite);
    ASSERT_FALSE(files.empty());
    EXPECT_GE(files.size(), versions_before) << "a crash never removes a stored version";
    for (const std::string& file : files) {
      EXPECT_TRUE(LoadModelFile(file).ok()) << file << " is a partial or corrupt version";
    }
    // On restart the newest version serves and answers as its file does.
    auto again = StartOn(dir.path());
    ASSERT_NE(again, nullptr);
    const auto [version, answer] = ServedAnswer(*again, request);
    EXPECT_EQ(version, VersionOf(files.back())) << answer;
    v1::LocalizeResponse expected;
    ASSERT_TRUE(expected.ParseFromString(LocalAnswer(files.back(), request)));
    expected.clear_site();
    expected.clear_model_version();
    EXPECT_EQ(answer, expected.SerializeAsString()) << "served answer differs from " << files.back();
    EXPECT_EQ(again->Stop(), 0) << again->Log();
  }
  EXPECT_GT(interrupted, 0) << "no kill landed before a retrain answered";
}

void Truncate(const std::string& path) {
  const auto size = fs::file_size(path);
  fs::resize_file(path, size / 2);
}

void FlipBit(const std::string& path) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  const auto size = static_cast<std::streamoff>(fs::file_size(path));
  f.seekg(size / 2);
  char c = 0;
  f.read(&c, 1);
  c ^= 0x10;
  f.seekp(size / 2);
  f.write(&c, 1);
}

std::string ReadyBody(const testing::ServerProcess& server, int* status) {
  testing::HttpAnswer a = testing::HttpCall(server.http_base(), "GET", "/readyz");
  *status = a.status;
  return a.body;
}

TEST(CrashSafetyTest, CorruptModelFilesAreRefusedAndOlderOrOtherSitesServe) {
  testing::ScopedTempDir dir("fabloc-corrupt");
  const std::vector<LabelledScan> scans = Scans(22);
  const v1::LocalizeRequest campus = Reference(kSite, scans);
  const v1::LocalizeRequest annex = Reference("annex", scans);
  const v1::LocalizeRequest lonely = Reference("lonely", scans);
  std::string campus_v1_answer;
  {
    auto server = StartOn(dir.path());
    ASSERT_NE(server, nullptr);
    ASSERT_TRUE(Train(*server, kSite, scans, 1).ok());
    campus_v1_answer = ServedAnswer(*server, campus).second;
    ASSERT_TRUE(Train(*server, kSite, scans, 2).ok());  // campus 000002: truncated below
    ASSERT_TRUE(Train(*server, "annex", scans, 3).ok());
    ASSERT_TRUE(Train(*server, "lonely", scans, 4).ok());  // its only version: bit-flipped below
    EXPECT_EQ(server->Stop(), 0);
  }
  const std::string campus_v2 = dir.path() + "/campus/000002.fabloc";
  const std::string annex_v2 = dir.path() + "/annex/000002.fabloc";
  const std::string lonely_v1 = dir.path() + "/lonely/000001.fabloc";
  ASSERT_TRUE(fs::exists(campus_v2));
  Truncate(campus_v2);
  std::ofstream(annex_v2, std::ios::binary).flush();  // an empty newest version
  FlipBit(lonely_v1);

  auto server = StartOn(dir.path());
  ASSERT_NE(server, nullptr) << "corrupt files must not stop the start";
  const std::string log = server->Log();
  EXPECT_THAT(log, HasSubstr(campus_v2));
  EXPECT_THAT(log, HasSubstr(annex_v2));
  EXPECT_THAT(log, HasSubstr(lonely_v1));

  const auto [campus_version, campus_answer] = ServedAnswer(*server, campus);
  EXPECT_EQ(campus_version, "000001") << "the older good version serves";
  EXPECT_EQ(campus_answer, campus_v1_answer);
  EXPECT_EQ(ServedAnswer(*server, annex).first, "000001");
  auto lonely_answer = Grpc(*server)->Localize(lonely);
  EXPECT_EQ(lonely_answer.status().code(), StatusCode::kUnavailable);
  auto lonely_site = Grpc(*server)->GetSite("lonely");
  ASSERT_TRUE(lonely_site.ok()) << lonely_site.status().ToString();
  EXPECT_EQ(lonely_site->state(), v1::Site::FAILED);
  EXPECT_THAT(lonely_site->error(), HasSubstr(lonely_v1));

  // Readiness names the failed site and stays the same from one probe to the next.
  int status = 0;
  const std::string first = ReadyBody(*server, &status);
  EXPECT_EQ(status, 503) << first;
  const nlohmann::json ready = nlohmann::json::parse(first, nullptr, false);
  ASSERT_TRUE(ready.is_object()) << first;
  std::map<std::string, std::string> states;
  for (const auto& site : ready["sites"]) states[site["name"]] = site["state"];
  EXPECT_EQ(states["campus"], "SERVING");
  EXPECT_EQ(states["annex"], "SERVING");
  EXPECT_EQ(states["lonely"], "FAILED");
  for (int i = 0; i < 10; ++i) {
    int again = 0;
    EXPECT_EQ(ReadyBody(*server, &again), first);
    EXPECT_EQ(again, status);
  }

  // A corrupt file that appears later (another replica, a disk fault) is refused the same way.
  const std::string annex_v7 = dir.path() + "/annex/000007.fabloc";
  {
    std::ofstream junk(annex_v7 + ".partial", std::ios::binary);
    junk << std::string("FABLOCM\n") + std::string(5000, '\x5a');
  }
  fs::rename(annex_v7 + ".partial", annex_v7);
  ASSERT_TRUE(testing::WaitFor([&] { return server->Log().find(annex_v7) != std::string::npos; },
                               std::chrono::seconds(60)))
      << server->Log();
  EXPECT_EQ(ServedAnswer(*server, annex).first, "000001");

  // Retraining the failed site repairs it; then every site is ready.
  ASSERT_TRUE(Train(*server, "lonely", scans, 5).ok());
  EXPECT_TRUE(Grpc(*server)->Localize(lonely).ok());
  ASSERT_TRUE(testing::WaitFor([&] {
    int s = 0;
    ReadyBody(*server, &s);
    return s == 200;
  })) << ReadyBody(*server, &status);
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

}  // namespace
}  // namespace fabloc
