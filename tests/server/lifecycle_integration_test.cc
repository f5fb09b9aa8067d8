// Integration tests of the real fabloc-server for what a new user meets first, over both protocols:
// the first training right after a start with a default site waits its turn instead of being
// refused (and says where it stands); gRPC health follows readiness; a scan of unknown access
// points gets no location (NO_KNOWN_ACCESS_POINT), told apart from a missing site
// (SITE_NOT_FOUND); MAC-48 BSSIDs match in every spelling; leftovers of a crashed save are removed
// at start.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <fstream>
#include <thread>

#include <gmock/gmock.h>
#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/message_differencer.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "client/grpc_client.h"
#include "client/http_client.h"
#include "client/remote_status.h"
#include "core/csv_dataset.h"
#include "core/site_model.h"
#include "fabloc/v1/localizer.grpc.pb.h"
#include "tests/testing/grpc_health.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_process.h"
#include "tests/testing/uji_subset.h"

namespace fabloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::HttpCall;
using testing::ScopedTempDir;
using testing::ServerProcess;

using testing::Building0;
using testing::EveryNth;

// "WAP042" -> "AA:BB:CC:00:00:42": the same site with MAC-48 names, as a phone would report it.
std::vector<LabelledScan> WithMacNames(std::vector<LabelledScan> scans) {
  for (LabelledScan& scan : scans) {
    for (Reading& r : scan.readings) {
      const std::string digits = r.bssid.substr(3);  // three digits
      r.bssid = "AA:BB:CC:00:0" + digits.substr(0, 1) + ":" + digits.substr(1, 2);
    }
  }
  return scans;
}

v1::TrainOptions FixedOptions(uint64_t seed) {
  v1::TrainOptions options;
  options.set_pzge(0.3135);
  options.set_pzgne(0.0004);
  options.set_seed(seed);
  return options;
}

v1::LocalizeRequest RequestFor(const std::string& site, const std::vector<Reading>& readings) {
  v1::LocalizeRequest request;
  request.set_site(site);
  request.set_top_k(3);
  for (const Reading& r : readings) {
    v1::Reading* p = request.add_readings();
    p->set_bssid(r.bssid);
    p->set_rssi_dbm(r.rssi_dbm);
  }
  return request;
}

std::unique_ptr<client::Client> ClientFor(const ServerProcess& server, client::Protocol protocol) {
  client::ClientOptions options;
  options.address = protocol == client::Protocol::kGrpc ? server.grpc_target() : server.http_base();
  options.timeout = std::chrono::seconds(300);
  auto c = client::NewClient(protocol, options);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? std::move(*c) : nullptr;
}

void ScanToProto(const LabelledScan& scan, v1::LabelledScan* out) {
  for (const Reading& r : scan.readings) {
    v1::Reading* reading = out->add_readings();
    reading->set_bssid(r.bssid);
    reading->set_rssi_dbm(r.rssi_dbm);
  }
  out->mutable_location()->set_building(scan.location.building);
  out->mutable_location()->set_floor(scan.location.floor);
  out->mutable_location()->set_x(scan.location.x);
  out->mutable_location()->set_y(scan.location.y);
  out->set_user_id(scan.user_id);
}

// The body of an HTTP JSON Train: {"options": ..., "scans": [...]}.
std::string TrainJson(const v1::TrainOptions& options, const std::vector<LabelledScan>& scans) {
  v1::TrainBody body;
  *body.mutable_options() = options;
  for (const LabelledScan& s : scans) ScanToProto(s, body.add_scans());
  std::string json;
  EXPECT_TRUE(google::protobuf::util::MessageToJsonString(body, &json).ok());
  return json;
}

struct GrpcTrainAnswer {
  grpc::Status status;
  v1::TrainResponse response;
  std::string queue_position;  // initial metadata x-train-queue-position
  std::string queue_wait_ms;   // trailing metadata x-train-queue-wait-ms
};

// A Train stream on the generated stub, so the test sees the server's metadata.
GrpcTrainAnswer GrpcTrain(const ServerProcess& server, const std::string& site,
                          const v1::TrainOptions& options, const std::vector<LabelledScan>& scans) {
  auto channel = grpc::CreateChannel(server.grpc_target(), grpc::InsecureChannelCredentials());
  auto stub = v1::Localizer::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(300));
  GrpcTrainAnswer answer;
  auto writer = stub->Train(&context, &answer.response);
  v1::TrainRequest header;
  header.mutable_header()->set_site(site);
  *header.mutable_header()->mutable_options() = options;
  writer->Write(header);
  v1::TrainRequest batch;
  for (const LabelledScan& s : scans) ScanToProto(s, batch.add_scans());
  writer->Write(batch);
  writer->WritesDone();
  answer.status = writer->Finish();
  auto metadata_value = [](const std::multimap<grpc::string_ref, grpc::string_ref>& metadata,
                           const char* key) {
    auto it = metadata.find(key);
    return it == metadata.end() ? std::string() : std::string(it->second.data(), it->second.size());
  };
  answer.queue_position = metadata_value(context.GetServerInitialMetadata(), "x-train-queue-position");
  answer.queue_wait_ms = metadata_value(context.GetServerTrailingMetadata(), "x-train-queue-wait-ms");
  return answer;
}

std::string ToUjiCsv(const std::vector<LabelledScan>& scans) {
  std::set<std::string> names;
  for (const LabelledScan& s : scans)
    for (const Reading& r : s.readings) names.insert(r.bssid);
  std::vector<std::string> columns(names.begin(), names.end());
  std::ostringstream out;
  out.precision(17);
  for (const std::string& c : columns) out << c << ",";
  out << "LONGITUDE,LATITUDE,FLOOR,BUILDINGID,USERID,PHONEID,TIMESTAMP\n";
  for (const LabelledScan& s : scans) {
    std::map<std::string, double> heard;
    for (const Reading& r : s.readings) heard[r.bssid] = r.rssi_dbm;
    for (const std::string& c : columns) {
      auto it = heard.find(c);
      out << (it == heard.end() ? kUjiNotHeard : it->second) << ",";
    }
    out << s.location.x << "," << s.location.y << "," << s.location.floor << ","
        << s.location.building << "," << s.user_id << "," << s.phone_id << "," << s.timestamp << "\n";
  }
  return out.str();
}

// Issue 10, finding 1: the default site's first training holds the only slot for a while right
// after a start; trainings sent then wait their turn (and say so) instead of being refused.
// Meanwhile /readyz is 503 and gRPC health NOT_SERVING; both turn ready together.
TEST(LifecycleIntegrationTest, TheFirstTrainingsAfterAStartWithADefaultSiteWaitTheirTurn) {
  ScopedTempDir data;
  const std::string csv = data.path() + "/lobby.csv";
  std::ofstream(csv) << ToUjiCsv(EveryNth(Building0(), 3, 0));  // tuned: takes a while
  const std::vector<LabelledScan> scans = EveryNth(Building0(), 25, 3);
  const std::string http_body = TrainJson(FixedOptions(1), scans);
  auto server = ServerProcess::Start(
      {.args = {"--default-site", "lobby", "--default-site-csv", csv, "--train-threads", "1"}});
  ASSERT_NE(server, nullptr);

  auto channel = grpc::CreateChannel(server->grpc_target(), grpc::InsecureChannelCredentials());
  EXPECT_EQ(HttpCall(server->http_base(), "GET", "/readyz").status, 503);
  EXPECT_EQ(testing::GrpcHealthCheck(channel), testing::HealthStatus::kNotServing);

  testing::HttpAnswer over_http;
  GrpcTrainAnswer over_grpc;
  std::thread http_thread([&] {
    testing::HttpCallOptions options;
    options.timeout_seconds = 300;
    over_http = HttpCall(server->http_base(), "POST", "/v1/sites/lab:train", http_body, options);
  });
  std::thread grpc_thread([&] { over_grpc = GrpcTrain(*server, "annex", FixedOptions(2), scans); });
  http_thread.join();
  grpc_thread.join();

  ASSERT_EQ(over_http.status, 200) << over_http << "\n" << server->Log();
  ASSERT_TRUE(over_grpc.status.ok()) << over_grpc.status.error_message() << "\n" << server->Log();
  EXPECT_EQ(over_grpc.response.site().model_version(), "000001");
  // Both were admitted behind the default site's training and said so.
  const auto number = [](const std::string& text) { return text.empty() ? -1LL : std::stoll(text); };
  const auto header = [&](const char* key) {
    auto it = over_http.headers.find(key);
    return it == over_http.headers.end() ? std::string() : it->second;
  };
  EXPECT_GE(number(header("X-Train-Queue-Position")), 1) << over_http;
  EXPECT_GE(number(over_grpc.queue_position), 1);
  EXPECT_GT(number(header("X-Train-Queue-Wait-Ms")), 0);
  EXPECT_GT(number(over_grpc.queue_wait_ms), 0);
  EXPECT_THAT(server->Log(), HasSubstr("training queued behind"));

  ASSERT_TRUE(testing::WaitFor(
      [&] { return HttpCall(server->http_base(), "GET", "/readyz").status == 200; },
      std::chrono::seconds(300)));
  EXPECT_TRUE(testing::WaitFor(
      [&] { return testing::GrpcHealthCheck(channel) == testing::HealthStatus::kServing; }));
  channel.reset();
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

// Issue 10, finding 6: no location without evidence, and the reason tells why over both protocols.
TEST(LifecycleIntegrationTest, UnknownAccessPointsAndAMissingSiteAreToldApart) {
  auto server = ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  {
    auto trainer = ClientFor(*server, client::Protocol::kGrpc);
    client::TrainCall call;
    call.site = "campus";
    call.options = FixedOptions(4);
    ASSERT_TRUE(trainer->Train(call, EveryNth(Building0(), 4, 0)).ok());
  }
  const std::vector<Reading> unknown_readings = {Reading{"not-an-ap", -50.0},
                                                 Reading{"11:22:33:44:55:66", -60.0}};
  const std::vector<LabelledScan> trained = EveryNth(Building0(), 4, 0);
  const auto heard = std::find_if(trained.begin(), trained.end(),
                                  [](const LabelledScan& s) { return !s.readings.empty(); });
  ASSERT_NE(heard, trained.end());
  const std::vector<Reading> mixed = {Reading{"not-an-ap", -50.0}, heard->readings[0]};

  // gRPC: the code, and the reason in the google.rpc.ErrorInfo of the status details.
  auto channel = grpc::CreateChannel(server->grpc_target(), grpc::InsecureChannelCredentials());
  auto stub = v1::Localizer::NewStub(channel);
  auto grpc_localize = [&](const v1::LocalizeRequest& request) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::LocalizeResponse response;
    return stub->Localize(&context, request, &response);
  };
  grpc::Status unknown = grpc_localize(RequestFor("campus", unknown_readings));
  EXPECT_EQ(unknown.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(client::ReasonFromGrpcDetails(unknown.error_details()), "NO_KNOWN_ACCESS_POINT");
  EXPECT_THAT(unknown.error_message(), HasSubstr("none of the 2 access points"));
  grpc::Status missing = grpc_localize(RequestFor("nowhere", mixed));
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(client::ReasonFromGrpcDetails(missing.error_details()), "SITE_NOT_FOUND");
  // One known access point among unknown ones is evidence enough.
  EXPECT_TRUE(grpc_localize(RequestFor("campus", mixed)).ok());

  // HTTP: the JSON error body {"error": {"code", "reason", "message"}}.
  auto localize_json = [](const std::string& site, const std::vector<Reading>& readings) {
    std::string body;
    EXPECT_TRUE(google::protobuf::util::MessageToJsonString(RequestFor(site, readings), &body).ok());
    return body;
  };
  auto reason_of = [](const testing::HttpAnswer& answer) {
    const nlohmann::json json = nlohmann::json::parse(answer.body, nullptr, false);
    if (!json.is_object() || !json.contains("error") || !json["error"].contains("reason")) {
      return std::string();
    }
    return json["error"]["reason"].get<std::string>();
  };
  const std::string base = server->http_base();
  auto raw = HttpCall(base, "POST", "/v1/sites/campus:localize", localize_json("campus", unknown_readings));
  EXPECT_EQ(raw.status, 404) << raw;
  EXPECT_EQ(raw.error_code, "NOT_FOUND") << raw;
  EXPECT_EQ(reason_of(raw), "NO_KNOWN_ACCESS_POINT") << raw;
  EXPECT_EQ(raw.body.find("\"code\""), raw.body.find("\"error\":{") + 9) << "code comes first";
  auto gone = HttpCall(base, "POST", "/v1/sites/nowhere:localize", localize_json("nowhere", mixed));
  EXPECT_EQ(gone.status, 404) << gone;
  EXPECT_EQ(reason_of(gone), "SITE_NOT_FOUND") << gone;
  EXPECT_EQ(reason_of(HttpCall(base, "GET", "/v1/sites/nowhere")), "SITE_NOT_FOUND");
  EXPECT_EQ(HttpCall(base, "POST", "/v1/sites/campus:localize", localize_json("campus", mixed)).status, 200);
  EXPECT_EQ(reason_of(HttpCall(base, "GET", "/v2/nothing")), "ROUTE_NOT_FOUND");
  auto bad = HttpCall(base, "POST", "/v1/sites/campus:localize", "{\"topK\": -1}");
  EXPECT_EQ(bad.status, 400) << bad;
  EXPECT_EQ(reason_of(bad), "INVALID_ARGUMENT") << bad;
  stub.reset();
  channel.reset();
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

// Issue 10, finding 2: a site trained with upper-case MAC-48 BSSIDs answers lower-case, dashed and
// unseparated spellings of them exactly as it answers the spelling it was trained with.
TEST(LifecycleIntegrationTest, Mac48BssidsMatchInEverySpellingOverBothProtocols) {
  auto server = ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  auto grpc = ClientFor(*server, client::Protocol::kGrpc);
  auto http = ClientFor(*server, client::Protocol::kHttp);
  client::TrainCall call;
  call.site = "macs";
  call.options = FixedOptions(5);
  const std::vector<LabelledScan> scans = WithMacNames(EveryNth(Building0(), 4, 1));
  ASSERT_TRUE(grpc->Train(call, scans).ok());

  const std::vector<Reading> trained = WithMacNames(EveryNth(Building0(), 97, 5))[0].readings;
  ASSERT_THAT(trained[0].bssid, ::testing::StartsWith("AA:BB:CC:"));
  auto respell = [&](auto spell) {
    std::vector<Reading> out = trained;
    for (Reading& r : out) r.bssid = spell(r.bssid);
    return out;
  };
  auto lower = [](std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(c));
    return s;
  };
  const std::vector<std::vector<Reading>> spellings = {
      respell(lower),
      respell([](std::string s) {
        std::replace(s.begin(), s.end(), ':', '-');
        return s;
      }),
      respell([&](std::string s) {
        s.erase(std::remove(s.begin(), s.end(), ':'), s.end());
        return lower(s);
      }),
  };
  auto expected = grpc->Localize(RequestFor("macs", trained));
  ASSERT_TRUE(expected.ok()) << expected.status().ToString();
  EXPECT_EQ(expected->known_readings(), static_cast<int>(trained.size()));
  for (client::Client* c : {grpc.get(), http.get()}) {
    for (const std::vector<Reading>& readings : spellings) {
      auto answer = c->Localize(RequestFor("macs", readings));
      ASSERT_TRUE(answer.ok()) << readings[0].bssid << ": " << answer.status().ToString();
      EXPECT_EQ(answer->unknown_bssids(), 0) << readings[0].bssid;
      EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(*answer, *expected))
          << readings[0].bssid << "\n" << answer->ShortDebugString();
    }
  }
  grpc.reset();
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

// Issue 10, finding 7: temporary files a crash left in the model directory are removed at start
// (and logged); a fresh one of another replica sharing the directory is its save in flight, kept.
TEST(LifecycleIntegrationTest, LeftoversOfACrashedSaveAreRemovedAtStart) {
  ScopedTempDir models;
  char host[256] = {};
  ASSERT_EQ(gethostname(host, sizeof host - 1), 0);
  // A pid that no longer runs: a child that has exited and been reaped.
  const pid_t dead = fork();
  if (dead == 0) _exit(0);
  ASSERT_GT(dead, 0);
  ASSERT_EQ(waitpid(dead, nullptr, 0), dead);

  {
    auto first = ServerProcess::Start({.model_dir = models.path()});
    ASSERT_NE(first, nullptr);
    client::TrainCall call;
    call.site = "campus";
    call.options = FixedOptions(6);
    ASSERT_TRUE(ClientFor(*first, client::Protocol::kGrpc)->Train(call, EveryNth(Building0(), 25, 0)).ok());
    EXPECT_EQ(first->Stop(), 0);
  }
  const std::string site_dir = models.path() + "/campus";
  const std::string crashed = site_dir + "/.tmp-" + std::to_string(dead) + "-1-0@" + host + ".fabloc";
  const std::string stale = site_dir + "/.tmp-77-1-0@elsewhere.fabloc";
  const std::string in_flight = site_dir + "/.tmp-77-1-1@elsewhere.fabloc";
  const std::string half_deleted = models.path() + "/.deleted-annex-" + std::to_string(dead) + "-1-0@" + host;
  for (const std::string& path : {crashed, stale, in_flight}) std::ofstream(path) << "half a model";
  fs::create_directories(half_deleted + "/sub");
  fs::last_write_time(stale, fs::file_time_type::clock::now() - std::chrono::hours(2));

  auto server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  EXPECT_FALSE(fs::exists(crashed));
  EXPECT_FALSE(fs::exists(stale));
  EXPECT_FALSE(fs::exists(half_deleted));
  EXPECT_TRUE(fs::exists(in_flight)) << "another replica's save in flight was removed";
  EXPECT_THAT(server->Log(), HasSubstr("removed " + crashed));
  EXPECT_THAT(server->Log(), HasSubstr("left behind by an interrupted save or delete"));
  auto site = ClientFor(*server, client::Protocol::kHttp)->GetSite("campus");
  ASSERT_TRUE(site.ok());
  EXPECT_EQ(site->model_version(), "000001");
}

}  // namespace
}  // namespace fabloc
