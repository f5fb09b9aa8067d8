// Crash safety of the stored models, with the real server and real SIGKILLs.
//
// A server is killed again and again during a retrain: at delays spread over it (upload, training,
// saving), and at each step of the save itself (watched with inotify: temporary file created,
// written, version linked).
// Whatever the moment, every version file in the directory is complete, and on restart the newest
// of them serves and answers exactly as that file's model does: the previous good version, or
// the new complete one. Separately, truncated, bit-flipped and empty model files are refused at
// start (and when they appear later) with a log line naming the file; an older good version of the
// site serves, other sites are not affected, and a site with no good file is reported FAILED.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/inotify.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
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
#include "tests/testing/server_clients.h"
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
  return testing::ClientFor(server);
}

Status Train(const testing::ServerProcess& server, const std::string& site,
             const std::vector<LabelledScan>& scans, uint64_t seed) {
  client::TrainCall call;
  call.site = site;
  call.options.set_pzge(0.3135);
  call.options.set_pzgne(0.0004);
  call.options.set_seed(seed);
  call.batch_size = 50;
  // A training slot frees a moment after its answer is sent, so a retrain sent right after one
  // can find it still busy: RESOURCE_EXHAUSTED, which asks the client to retry.
  Status s;
  for (int attempt = 0; attempt < 50; ++attempt) {
    s = Grpc(server)->Train(call, scans).status();
    if (s.code() != StatusCode::kResourceExhausted) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return s;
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

// Sends SIGKILL to `pid` the moment a file event in `dir` matches: the server is then killed at
// a precise step of its save (temporary file created, written and closed, version linked).
class KillOnFileEvent {
 public:
  KillOnFileEvent(pid_t pid, const std::string& dir, uint32_t mask, std::string prefix)
      : fd_(inotify_init1(IN_NONBLOCK | IN_CLOEXEC)) {
    EXPECT_GE(fd_, 0);
    EXPECT_GE(inotify_add_watch(fd_, dir.c_str(), mask), 0) << dir;
    thread_ = std::thread([this, pid, prefix = std::move(prefix)] {
      alignas(inotify_event) char buffer[4096];
      while (!stop_.load()) {
        pollfd p{fd_, POLLIN, 0};
        if (poll(&p, 1, 20) <= 0) continue;
        const ssize_t n = read(fd_, buffer, sizeof buffer);
        for (ssize_t i = 0; i < n;) {
          const auto* event = reinterpret_cast<const inotify_event*>(buffer + i);
          if (event->len > 0 && std::string_view(event->name).starts_with(prefix)) {
            kill(pid, SIGKILL);
            fired_.store(true);
            return;
          }
          i += static_cast<ssize_t>(sizeof(inotify_event) + event->len);
        }
      }
    });
  }
  ~KillOnFileEvent() {
    stop_.store(true);
    thread_.join();
    close(fd_);
  }
  bool fired() const { return fired_.load(); }

 private:
  const int fd_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> fired_{false};
  std::thread thread_;
};

// How a round ends its server.
struct KillPlan {
  std::string name;
  double delay_fraction = 0;  // of a complete retrain, when no file event is awaited
  uint32_t event = 0;         // inotify mask to await in the site directory
  std::string prefix;         // of the file name the event must concern
};

TEST(CrashSafetyTest, SigkillDuringRetrainLeavesThePreviousOrTheNewCompleteModel) {
  testing::ScopedTempDir dir("fabloc-crash");
  const std::vector<LabelledScan> scans = Scans(21);
  const v1::LocalizeRequest request = Reference(kSite, scans);
  const std::string site_dir = dir.path() + "/" + kSite;
  std::chrono::steady_clock::duration retrain{};
  {
    auto server = StartOn(dir.path());
    ASSERT_NE(server, nullptr);
    ASSERT_TRUE(Train(*server, kSite, scans, 1).ok()) << server->Log();
    // One complete retrain sets the scale of the kill delays (nothing is asserted about speed).
    const auto start = std::chrono::steady_clock::now();
    ASSERT_TRUE(Train(*server, kSite, scans, 2).ok()) << server->Log();
    retrain = std::chrono::steady_clock::now() - start;
    server->Kill();  // even right after a finished save, a SIGKILL loses nothing
  }
  std::vector<KillPlan> plans;
  for (double f : {0.2, 0.5, 0.8, 0.9, 1.0, 1.1}) plans.push_back({"delay", f, 0, ""});
  for (int repeat = 0; repeat < 2; ++repeat) {
    plans.push_back({"temporary file created", 0, IN_CREATE, ".tmp-"});
    plans.push_back({"temporary file written", 0, IN_CLOSE_WRITE, ".tmp-"});
    plans.push_back({"version linked", 0, IN_CREATE, "0"});
  }
  int interrupted = 0;
  int fired = 0;
  for (size_t round = 0; round < plans.size(); ++round) {
    const KillPlan& plan = plans[round];
    SCOPED_TRACE("round " + std::to_string(round) + ": " + plan.name + " " +
                 std::to_string(plan.delay_fraction));
    const size_t versions_before = VersionFiles(dir.path(), kSite).size();
    {
      auto server = StartOn(dir.path());
      ASSERT_NE(server, nullptr);
      std::unique_ptr<KillOnFileEvent> trigger;
      if (plan.event != 0) {
        trigger = std::make_unique<KillOnFileEvent>(server->pid(), site_dir, plan.event, plan.prefix);
      }
      const auto start = std::chrono::steady_clock::now();
      Status trained;
      std::thread trainer([&] { trained = Train(*server, kSite, scans, 100 + round); });
      if (plan.event == 0) {
        std::this_thread::sleep_until(
            start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                        retrain * plan.delay_fraction));
        server->Kill();
      }
      trainer.join();
      if (trigger) {
        fired += trigger->fired();
        EXPECT_TRUE(trigger->fired()) << "the save never reached '" << plan.name << "'; the retrain answered "
                                      << trained.ToString() << "\n" << server->Log();
        trigger.reset();
      }
      server->Kill();
      if (!trained.ok()) ++interrupted;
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
  RecordProperty("retrain_ms", static_cast<int>(
      std::chrono::duration_cast<std::chrono::milliseconds>(retrain).count()));
  RecordProperty("interrupted_retrains", interrupted);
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
