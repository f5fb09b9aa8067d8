// Integration tests of the real fabloc-server binary on loopback: training over gRPC (streaming)
// and over HTTP (CSV), answers over both protocols identical to the core engine running the model
// file the server stored, restart from the model directory, fallback past a corrupt version,
// deletion, health and readiness, and a retrain under concurrent load from both protocols.
//
// Sites are one UJIIndoorLoc building (or part of one) with fixed detector parameters, so each
// training takes seconds, not minutes.
#ifndef CPPHTTPLIB_OPENSSL_SUPPORT
#define CPPHTTPLIB_OPENSSL_SUPPORT
#endif
#include <httplib.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <gmock/gmock.h>
#include <google/protobuf/util/message_differencer.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/grpc_client.h"
#include "client/http_client.h"
#include "core/csv_dataset.h"
#include "core/site_model.h"
#include "server/model_store.h"
#include "tests/testing/server_process.h"
#include "tests/testing/uji_subset.h"

namespace fabloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ScopedTempDir;
using testing::ServerProcess;
using testing::ServerProcessOptions;

constexpr double kPzge = 0.3135;
constexpr double kPzgne = 0.0004;
constexpr int kTopK = 5;

using testing::Building0;
using testing::EveryNth;

// The queries every test asks: scans spread over the building, with their real readings.
std::vector<LabelledScan> Queries() { return EveryNth(Building0(), 173, 11); }

v1::TrainOptions FixedOptions(uint64_t seed) {
  v1::TrainOptions options;
  options.set_pzge(kPzge);
  options.set_pzgne(kPzgne);
  options.set_seed(seed);
  return options;
}

v1::LocalizeRequest RequestFor(const std::string& site, const LabelledScan& scan) {
  v1::LocalizeRequest request;
  request.set_site(site);
  request.set_top_k(kTopK);
  for (const Reading& r : scan.readings) {
    v1::Reading* p = request.add_readings();
    p->set_bssid(r.bssid);
    p->set_rssi_dbm(r.rssi_dbm);
  }
  return request;
}

// The UJIIndoorLoc CSV layout of `scans` (100 = not heard), as an HTTP client would upload it.
std::string ToUjiCsv(const std::vector<LabelledScan>& scans) {
  std::set<std::string> bssid_set;
  for (const LabelledScan& s : scans)
    for (const Reading& r : s.readings) bssid_set.insert(r.bssid);
  std::vector<std::string> bssids(bssid_set.begin(), bssid_set.end());
  std::map<std::string, size_t> column;
  for (size_t i = 0; i < bssids.size(); ++i) column[bssids[i]] = i;
  std::ostringstream out;
  out.precision(17);
  for (const std::string& b : bssids) out << b << ",";
  out << "LONGITUDE,LATITUDE,FLOOR,BUILDINGID,USERID,PHONEID,TIMESTAMP\n";
  std::vector<double> row(bssids.size());
  for (const LabelledScan& s : scans) {
    std::fill(row.begin(), row.end(), kUjiNotHeard);
    for (const Reading& r : s.readings) row[column[r.bssid]] = r.rssi_dbm;
    for (double v : row) out << v << ",";
    out << s.location.x << "," << s.location.y << "," << s.location.floor << ","
        << s.location.building << "," << s.user_id << "," << s.phone_id << "," << s.timestamp << "\n";
  }
  return out.str();
}

// Tests drop their gRPC clients before stopping a server: an idle channel only notices the server's
// GOAWAY at gRPC's next backup poll (5 s), and the server's drain waits for the connection to close.
std::unique_ptr<client::Client> GrpcClientFor(const ServerProcess& server) {
  client::ClientOptions options;
  options.address = server.grpc_target();
  options.timeout = std::chrono::seconds(60);
  auto c = client::NewClient(client::Protocol::kGrpc, options);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? std::move(*c) : nullptr;
}

std::unique_ptr<client::HttpClient> HttpClientFor(const ServerProcess& server) {
  client::ClientOptions options;
  options.address = server.http_base();
  options.timeout = std::chrono::seconds(60);
  auto c = client::HttpClient::Create(options);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? std::move(*c) : nullptr;
}

// The engine's own answer, in proto form, for comparison with what the server sent.
void ExpectSameAsEngine(const SiteModel& model, const LabelledScan& query,
                        const v1::LocalizeResponse& answer, const std::string& what) {
  LocalizeOptions options;
  options.answer = AnswerMode::kPosterior;
  options.top_k = kTopK;
  auto expected = model.Localize(query.readings, options);
  ASSERT_TRUE(expected.ok()) << expected.status().ToString();
  EXPECT_EQ(answer.location().building(), expected->location.building) << what;
  EXPECT_EQ(answer.location().floor(), expected->location.floor) << what;
  EXPECT_EQ(answer.location().x(), expected->location.x) << what;
  EXPECT_EQ(answer.location().y(), expected->location.y) << what;
  EXPECT_EQ(answer.confidence(), expected->confidence) << what;
  EXPECT_EQ(answer.new_place_probability(), expected->new_place_probability) << what;
  EXPECT_EQ(answer.unknown_bssids(), expected->unknown_bssids) << what;
  EXPECT_EQ(answer.known_readings(), expected->known_readings) << what;
  ASSERT_EQ(answer.matches_size(), static_cast<int>(expected->matches.size())) << what;
  for (int i = 0; i < answer.matches_size(); ++i) {
    EXPECT_EQ(answer.matches(i).place_id(), expected->matches[i].place_id) << what << " match " << i;
    EXPECT_EQ(answer.matches(i).probability(), expected->matches[i].probability) << what;
    EXPECT_EQ(answer.matches(i).log_likelihood(), expected->matches[i].log_likelihood) << what;
  }
}

// Localizes every query over both protocols and checks both against the stored model file.
void ExpectServerMatchesStoredModel(const ServerProcess& server, const std::string& site,
                                    const std::string& version) {
  const std::string path = server.model_dir() + "/" + site + "/" + version + ".fabloc";
  auto model = LoadModelFile(path);
  ASSERT_TRUE(model.ok()) << path << ": " << model.status().ToString();
  auto grpc = GrpcClientFor(server);
  auto http = HttpClientFor(server);
  ASSERT_TRUE(grpc && http);
  for (const LabelledScan& query : Queries()) {
    const v1::LocalizeRequest request = RequestFor(site, query);
    auto over_grpc = grpc->Localize(request);
    auto over_http = http->Localize(request);
    ASSERT_TRUE(over_grpc.ok()) << over_grpc.status().ToString();
    ASSERT_TRUE(over_http.ok()) << over_http.status().ToString();
    EXPECT_EQ(over_grpc->site(), site);
    EXPECT_EQ(over_grpc->model_version(), version);
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(*over_grpc, *over_http))
        << "gRPC: " << over_grpc->ShortDebugString() << "\nHTTP: " << over_http->ShortDebugString();
    ExpectSameAsEngine(**model, query, *over_grpc, "gRPC answer");
  }
}

// A model file of building 0 trained in this process, copied into a model dir to give a server
// a stored site without spending a training on it.
const std::string& PretrainedModelFile() {
  static const std::string* path = [] {
    static ScopedTempDir dir("fabloc-pretrained");
    TrainOptions options;
    options.detector = DetectorParams{kPzge, kPzgne};
    options.threads = 2;
    auto model = SiteModel::Train(EveryNth(Building0(), 2, 0), options);
    EXPECT_TRUE(model.ok()) << model.status().ToString();
    auto* p = new std::string(dir.path() + "/model.fabloc");
    if (model.ok()) {
      EXPECT_TRUE(SaveModelFile(**model, *p).ok());
    }
    return p;
  }();
  return *path;
}

void InstallModel(const std::string& model_dir, const std::string& site, const std::string& version) {
  fs::create_directories(model_dir + "/" + site);
  fs::copy_file(PretrainedModelFile(), model_dir + "/" + site + "/" + version + ".fabloc",
                fs::copy_options::overwrite_existing);
}

TEST(ServerIntegrationTest, TrainsOverGrpcStreamAndAnswersLikeTheEngine) {
  auto server = ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  auto grpc = GrpcClientFor(*server);
  client::TrainCall call;
  call.site = "grpc-site";
  call.options = FixedOptions(3);
  call.batch_size = 400;  // several stream messages
  const std::vector<LabelledScan> scans = EveryNth(Building0(), 2, 1);
  auto trained = grpc->Train(call, scans);
  ASSERT_TRUE(trained.ok()) << trained.status().ToString() << "\n" << server->Log();
  EXPECT_EQ(trained->scans(), scans.size());
  EXPECT_EQ(trained->site().name(), "grpc-site");
  EXPECT_EQ(trained->site().model_version(), "000001");
  EXPECT_EQ(trained->site().state(), v1::Site::SERVING);
  EXPECT_GT(trained->site().places(), 0u);
  EXPECT_DOUBLE_EQ(trained->site().pzge(), kPzge);
  ExpectServerMatchesStoredModel(*server, "grpc-site", "000001");
  grpc.reset();
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

// A Train sent the moment the previous one answered must get the freed slot, not "every training
// slot is busy" (the pool thread that answered is still finishing its task then).
TEST(ServerIntegrationTest, BackToBackTrainingsAreAllAdmitted) {
  auto server = ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  auto grpc = GrpcClientFor(*server);
  const std::vector<LabelledScan> scans = EveryNth(Building0(), 25, 3);
  for (int round = 1; round <= 8; ++round) {
    client::TrainCall call;
    call.site = "back-to-back";
    call.options = FixedOptions(static_cast<uint64_t>(round));
    auto trained = grpc->Train(call, scans);
    ASSERT_TRUE(trained.ok()) << "round " << round << ": " << trained.status().ToString();
    EXPECT_EQ(trained->site().model_version(), server::ModelStore::FormatVersion(static_cast<uint64_t>(round)));
  }
  grpc.reset();
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

TEST(ServerIntegrationTest, TrainsOverHttpCsvAndAnswersLikeTheEngine) {
  auto server = ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  httplib::Client http("127.0.0.1", server->http_port());
  http.set_read_timeout(600, 0);
  const std::vector<LabelledScan> scans = EveryNth(Building0(), 2, 0);
  auto res = http.Post("/v1/sites/csv-site:train?pzge=0.3135&pzgne=0.0004&seed=5", ToUjiCsv(scans),
                       "text/csv");
  ASSERT_TRUE(res) << httplib::to_string(res.error());
  ASSERT_EQ(res->status, 200) << res->body << "\n" << server->Log();
  const auto body = nlohmann::json::parse(res->body);
  EXPECT_EQ(body["scans"].get<int>(), static_cast<int>(scans.size()));
  EXPECT_EQ(body["site"]["modelVersion"], "000001");
  EXPECT_EQ(body["site"]["state"], "SERVING");
  ExpectServerMatchesStoredModel(*server, "csv-site", "000001");

  // A CSV with an unknown option is refused, naming the parameter, and stores nothing.
  auto bad = http.Post("/v1/sites/csv-site:train?pzgee=0.3", ToUjiCsv(scans), "text/csv");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_THAT(bad->body, HasSubstr("pzgee"));
  EXPECT_EQ(server->Stop(), 0);
  EXPECT_FALSE(fs::exists(server->model_dir() + "/csv-site/000002.fabloc"));
}

TEST(ServerIntegrationTest, HttpJsonTrainBodyAndSnakeCaseInput) {
  auto server = ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  // The TrainBody shape, snake_case on input; a small part of the building keeps it quick.
  v1::TrainBody body;
  *body.mutable_options() = FixedOptions(1);
  for (const LabelledScan& s : EveryNth(Building0(), 8, 0)) {
    v1::LabelledScan* p = body.add_scans();
    for (const Reading& r : s.readings) {
      p->add_readings()->set_bssid(r.bssid);
      p->mutable_readings()->rbegin()->set_rssi_dbm(r.rssi_dbm);
    }
    p->mutable_location()->set_floor(s.location.floor);
    p->mutable_location()->set_x(s.location.x);
    p->mutable_location()->set_y(s.location.y);
  }
  std::string json;
  google::protobuf::util::JsonPrintOptions print;
  print.preserve_proto_field_names = true;
  ASSERT_TRUE(google::protobuf::util::MessageToJsonString(body, &json, print).ok());
  ASSERT_THAT(json, HasSubstr("rssi_dbm"));
  httplib::Client http("127.0.0.1", server->http_port());
  http.set_read_timeout(600, 0);
  auto res = http.Post("/v1/sites/json-site:train", json, "application/json");
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200) << res->body;
  auto answer = http.Post("/v1/sites/json-site:localize",
                          R"({"readings":[{"bssid":"WAP007","rssi_dbm":-70}],"top_k":2})",
                          "application/json");
  ASSERT_TRUE(answer);
  EXPECT_EQ(answer->status, 200) << answer->body;
  const auto parsed = nlohmann::json::parse(answer->body);
  EXPECT_EQ(parsed["modelVersion"], "000001");  // lowerCamelCase out
  EXPECT_EQ(parsed["matches"].size(), 2u);

  // A site in the body that contradicts the path is refused.
  auto mismatch = http.Post("/v1/sites/json-site:localize", R"({"site":"other","readings":[]})",
                            "application/json");
  ASSERT_TRUE(mismatch);
  EXPECT_EQ(mismatch->status, 400);
  EXPECT_THAT(mismatch->body, HasSubstr("\"INVALID_ARGUMENT\""));
}

TEST(ServerIntegrationTest, RestartServesTheSameAnswersFromTheStoredModel) {
  ScopedTempDir models;
  std::vector<v1::LocalizeResponse> before;
  {
    auto server = ServerProcess::Start({.model_dir = models.path()});
    ASSERT_NE(server, nullptr);
    auto grpc = GrpcClientFor(*server);
    client::TrainCall call;
    call.site = "campus";
    call.options = FixedOptions(9);
    ASSERT_TRUE(grpc->Train(call, EveryNth(Building0(), 3, 0)).ok()) << server->Log();
    for (const LabelledScan& q : Queries()) {
      auto r = grpc->Localize(RequestFor("campus", q));
      ASSERT_TRUE(r.ok()) << r.status().ToString();
      before.push_back(*r);
    }
    grpc.reset();
    EXPECT_EQ(server->Stop(SIGTERM), 0) << server->Log();
  }
  auto server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  EXPECT_THAT(server->Log(), HasSubstr("loaded version 000001"));
  auto http = HttpClientFor(*server);
  auto site = http->GetSite("campus");
  ASSERT_TRUE(site.ok()) << site.status().ToString();
  EXPECT_EQ(site->model_version(), "000001");
  EXPECT_EQ(site->state(), v1::Site::SERVING);
  const std::vector<LabelledScan> queries = Queries();
  for (size_t i = 0; i < queries.size(); ++i) {
    auto r = http->Localize(RequestFor("campus", queries[i]));
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(*r, before[i]))
        << "query " << i << ": " << r->ShortDebugString() << " vs " << before[i].ShortDebugString();
  }
}

TEST(ServerIntegrationTest, CorruptNewestVersionIsSkippedAndTheOlderOneServes) {
  ScopedTempDir models;
  InstallModel(models.path(), "campus", "000001");
  InstallModel(models.path(), "only-bad", "000001");
  {
    // Version 2 of campus is the good file with its middle bytes flipped; only-bad has nothing good.
    std::string bytes;
    {
      std::ifstream in(PretrainedModelFile(), std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    bytes[bytes.size() / 2] ^= 0x5a;
    std::ofstream(models.path() + "/campus/000002.fabloc", std::ios::binary) << bytes;
    std::ofstream(models.path() + "/only-bad/000001.fabloc", std::ios::binary | std::ios::trunc)
        << bytes.substr(0, bytes.size() / 3);
  }
  auto server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  EXPECT_THAT(server->Log(), HasSubstr("campus/000002.fabloc"));
  auto grpc = GrpcClientFor(*server);
  auto site = grpc->GetSite("campus");
  ASSERT_TRUE(site.ok());
  EXPECT_EQ(site->model_version(), "000001");
  EXPECT_EQ(site->state(), v1::Site::SERVING);
  EXPECT_THAT(site->error(), HasSubstr("000002.fabloc")) << "the refused version is reported";
  auto bad = grpc->GetSite("only-bad");
  ASSERT_TRUE(bad.ok());
  EXPECT_EQ(bad->state(), v1::Site::FAILED);
  EXPECT_THAT(bad->error(), HasSubstr("000001.fabloc"));
  EXPECT_EQ(grpc->Localize(RequestFor("only-bad", Queries()[0])).status().code(),
            StatusCode::kUnavailable);
  ExpectServerMatchesStoredModel(*server, "campus", "000001");

  // Not every stored site loaded: not ready, and the body says which one and why.
  auto http = HttpClientFor(*server);
  auto ready = http->Get("/readyz");
  ASSERT_TRUE(ready.ok());
  EXPECT_EQ(ready->first, 503);
  EXPECT_THAT(ready->second, HasSubstr("\"only-bad\""));
  EXPECT_THAT(ready->second, HasSubstr("FAILED"));
}

TEST(ServerIntegrationTest, DeletedSiteIsGoneOverBothProtocolsAndOnDisk) {
  ScopedTempDir models;
  InstallModel(models.path(), "doomed", "000001");
  InstallModel(models.path(), "kept", "000001");
  auto server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  httplib::Client http("127.0.0.1", server->http_port());
  auto del = http.Delete("/v1/sites/doomed");
  ASSERT_TRUE(del);
  EXPECT_EQ(del->status, 200) << del->body;
  auto get = http.Get("/v1/sites/doomed");
  ASSERT_TRUE(get);
  EXPECT_EQ(get->status, 404);
  EXPECT_THAT(get->body, HasSubstr("\"NOT_FOUND\""));
  auto again = http.Delete("/v1/sites/doomed");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 404);

  auto grpc = GrpcClientFor(*server);
  EXPECT_EQ(grpc->Localize(RequestFor("doomed", Queries()[0])).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(grpc->DeleteSite("doomed").code(), StatusCode::kNotFound);
  auto list = grpc->ListSites();
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->sites_size(), 1);
  EXPECT_EQ(list->sites(0).name(), "kept");
  EXPECT_FALSE(fs::exists(models.path() + "/doomed"));

  // And it stays gone after a restart.
  grpc.reset();
  EXPECT_EQ(server->Stop(), 0);
  server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(GrpcClientFor(*server)->GetSite("doomed").status().code(), StatusCode::kNotFound);
}

// grpc.health.v1.Health/Check for service "" over a generic stub (no generated health code needed):
// the response is field 1 (status) = SERVING (1).
TEST(ServerIntegrationTest, HealthReadinessMetricsAndRequestIds) {
  ScopedTempDir models;
  InstallModel(models.path(), "campus", "000001");
  auto server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);

  auto channel = grpc::CreateChannel(server->grpc_target(), grpc::InsecureChannelCredentials());
  grpc::GenericStub stub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  grpc::ByteBuffer request;  // empty HealthCheckRequest
  grpc::ByteBuffer response;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  grpc::Slice empty;
  request = grpc::ByteBuffer(&empty, 1);
  stub.UnaryCall(&context, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request, &response,
                 [&](grpc::Status s) {
                   std::lock_guard<std::mutex> lock(mu);
                   status = s;
                   done = true;
                   cv.notify_all();
                 });
  {
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [&] { return done; });
  }
  ASSERT_TRUE(status.ok()) << status.error_message();
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));

  httplib::Client http("127.0.0.1", server->http_port());
  auto health = http.Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  auto ready = http.Get("/readyz");
  ASSERT_TRUE(ready);
  EXPECT_EQ(ready->status, 200) << ready->body;
  EXPECT_THAT(ready->body, HasSubstr("\"campus\""));

  httplib::Headers headers = {{"X-Request-Id", "test-id-42"}};
  auto answer = http.Post("/v1/sites/campus:localize", headers,
                          R"({"readings":[{"bssid":"WAP007","rssiDbm":-70}]})", "application/json");
  ASSERT_TRUE(answer);
  EXPECT_EQ(answer->status, 200) << answer->body;
  EXPECT_EQ(answer->get_header_value("X-Request-Id"), "test-id-42");
  auto route = http.Get("/v2/nothing");
  ASSERT_TRUE(route);
  EXPECT_EQ(route->status, 404);
  EXPECT_THAT(route->body, HasSubstr("\"NOT_FOUND\""));

  auto not_json = http.Post("/v1/sites/campus:localize", "{readings", "application/json");
  ASSERT_TRUE(not_json);
  EXPECT_EQ(not_json->status, 400);

  auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  // Refusals before the service (an unparseable body) are counted too.
  EXPECT_THAT(metrics->body,
              HasSubstr(R"(fabloc_requests_total{protocol="http",method="Localize",site="",code="INVALID_ARGUMENT"} 1)"));
  EXPECT_THAT(metrics->body,
              HasSubstr(R"(fabloc_requests_total{protocol="http",method="Localize",site="campus",code="OK"} 1)"));
  EXPECT_THAT(metrics->body, HasSubstr("fabloc_site_model_bytes{site=\"campus\""));
}

// The engine's buffers are lent to each localize (core/query_scratch.h): however many HTTP and
// gRPC threads take requests, the server holds no more sets than localizes ran at once, which the
// localize pool's places bound.
TEST(ServerIntegrationTest, EngineScratchSetsAreNoMoreThanThePoolsPlaces) {
  ScopedTempDir models;
  InstallModel(models.path(), "campus", "000001");
  auto server = ServerProcess::Start({.args = {"--threads", "2"}, .model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  const std::vector<LabelledScan> queries = Queries();
  std::vector<std::unique_ptr<client::Client>> clients;
  for (int i = 0; i < 4; ++i) clients.push_back(GrpcClientFor(*server));
  for (int i = 0; i < 4; ++i) clients.push_back(HttpClientFor(*server));
  std::atomic<int> failed{0};
  std::vector<std::thread> threads;
  for (auto& c : clients) {
    threads.emplace_back([&, client = c.get()] {
      for (int round = 0; round < 5; ++round) {
        for (const LabelledScan& q : queries) failed += !client->Localize(RequestFor("campus", q)).ok();
      }
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(failed.load(), 0);

  httplib::Client http("127.0.0.1", server->http_port());
  auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  const std::string key = "\nfabloc_engine_scratch_sets ";
  const size_t at = metrics->body.find(key);
  ASSERT_NE(at, std::string::npos) << metrics->body;
  const int sets = std::stoi(metrics->body.substr(at + key.size()));
  EXPECT_GE(sets, 1);
  EXPECT_LE(sets, 2) << "8 clients at once, 2 places";
  clients.clear();
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

// ThreadSanitizer runs the server 5 to 15 times slower: its waits scale by the factor the suite's
// time limits do under it (tests/CMakeLists.txt).
#if defined(__SANITIZE_THREAD__)
constexpr int kSanitizerSlowdown = 4;
#else
constexpr int kSanitizerSlowdown = 1;
#endif

TEST(ServerIntegrationTest, RetrainUnderConcurrentLoadFailsNoRequest) {
  ScopedTempDir models;
  InstallModel(models.path(), "campus", "000001");
  auto server = ServerProcess::Start({.model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  const std::vector<LabelledScan> queries = Queries();

  std::atomic<bool> stop{false};
  std::atomic<int> ok{0};
  std::atomic<int> failed{0};
  std::mutex mu;
  std::set<std::string> versions_seen;  // guarded by mu
  std::string first_failure;            // guarded by mu
  auto run_client = [&](client::Client* c) {
    std::set<std::string> seen;
    for (size_t i = 0; !stop.load(); ++i) {
      auto r = c->Localize(RequestFor("campus", queries[i % queries.size()]));
      if (r.ok()) {
        ok.fetch_add(1);
        seen.insert(r->model_version());
      } else {
        failed.fetch_add(1);
        std::lock_guard<std::mutex> lock(mu);
        if (first_failure.empty()) first_failure = r.status().ToString();
      }
    }
    std::lock_guard<std::mutex> lock(mu);
    versions_seen.insert(seen.begin(), seen.end());
  };
  std::vector<std::unique_ptr<client::Client>> clients;
  for (int i = 0; i < 2; ++i) clients.push_back(GrpcClientFor(*server));
  for (int i = 0; i < 2; ++i) clients.push_back(HttpClientFor(*server));
  std::vector<std::thread> threads;
  for (auto& c : clients) threads.emplace_back(run_client, c.get());

  const auto patience = std::chrono::seconds(120) * kSanitizerSlowdown;
  if (!testing::WaitFor([&] { return ok.load() >= 50; }, patience)) {
    stop.store(true);
    for (std::thread& t : threads) t.join();
    FAIL() << "50 answers did not come in " << patience.count() << " s: " << ok.load() << " answered, "
           << failed.load() << " failed (first: " << first_failure << ")\nserver log:\n"
           << server->Log();
  }
  auto trainer = GrpcClientFor(*server);
  client::TrainCall call;
  call.site = "campus";
  call.options = FixedOptions(21);
  const int ok_before_training = ok.load();
  auto trained = trainer->Train(call, EveryNth(Building0(), 3, 1));
  const int ok_at_swap = ok.load();
  EXPECT_GT(ok_at_swap, ok_before_training) << "no request was answered while the site retrained";
  // No ASSERT while the clients run: a test that returns with their threads joinable aborts.
  EXPECT_TRUE(trained.ok()) << trained.status().ToString();
  if (trained.ok()) {
    EXPECT_EQ(trained->site().model_version(), "000002");
  }
  // Keep the load on a while the new model serves.
  EXPECT_TRUE(testing::WaitFor([&] { return ok.load() >= ok_at_swap + 100; }, patience));
  stop.store(true);
  for (std::thread& t : threads) t.join();

  EXPECT_EQ(failed.load(), 0) << "first failure: " << first_failure;
  EXPECT_EQ(versions_seen, (std::set<std::string>{"000001", "000002"}));
  auto site = trainer->GetSite("campus");
  ASSERT_TRUE(site.ok());
  EXPECT_EQ(site->model_version(), "000002");
  EXPECT_FALSE(site->retraining());
  ExpectServerMatchesStoredModel(*server, "campus", "000002");
  trainer.reset();
  clients.clear();
  EXPECT_EQ(server->Stop(), 0) << server->Log();
}

TEST(ServerIntegrationTest, DefaultSiteTrainsFromItsCsvOnlyWhenNothingIsStored) {
  ScopedTempDir models;
  ScopedTempDir data;
  const std::string csv = data.path() + "/lobby.csv";
  std::ofstream(csv) << ToUjiCsv(EveryNth(Building0(), 6, 0));
  const std::vector<std::string> args = {"--default-site", "lobby", "--default-site-csv", csv,
                                         "--default-site-pzge", "0.3135", "--default-site-pzgne",
                                         "0.0004"};
  {
    auto server = ServerProcess::Start({.args = args, .model_dir = models.path()});
    ASSERT_NE(server, nullptr);
    // The listeners open at once; the site is TRAINING (and /readyz 503) until its model serves.
    auto http = HttpClientFor(*server);
    ASSERT_TRUE(testing::WaitFor([&] { return http->Get("/readyz")->first == 200; },
                                 std::chrono::seconds(180)))
        << server->Log();
    auto site = http->GetSite("lobby");
    ASSERT_TRUE(site.ok());
    EXPECT_EQ(site->model_version(), "000001");
    EXPECT_TRUE(fs::exists(models.path() + "/lobby/000001.fabloc"));
  }
  auto server = ServerProcess::Start({.args = args, .model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  EXPECT_THAT(server->Log(), HasSubstr("serving its stored model; not training it"));
  EXPECT_EQ(HttpClientFor(*server)->GetSite("lobby")->model_version(), "000001");
  EXPECT_FALSE(fs::exists(models.path() + "/lobby/000002.fabloc"));
}

TEST(ServerIntegrationTest, AFullQueueAnswersAtOnce503AndResourceExhausted) {
  ScopedTempDir models;
  InstallModel(models.path(), "campus", "000001");
  // One localize thread and no waiting room: any overlap of two requests is refused.
  auto server = ServerProcess::Start({.args = {"--threads", "1", "--queue", "0"},
                                      .model_dir = models.path()});
  ASSERT_NE(server, nullptr);
  const std::vector<LabelledScan> queries = Queries();
  std::atomic<bool> stop{false};
  std::atomic<int> ok{0}, http_refused{0}, grpc_refused{0}, unexpected{0};
  std::mutex mu;
  std::string first_unexpected;  // guarded by mu
  auto note_unexpected = [&](const std::string& what) {
    unexpected.fetch_add(1);
    std::lock_guard<std::mutex> lock(mu);
    if (first_unexpected.empty()) first_unexpected = what;
  };
  std::string body;
  google::protobuf::util::MessageToJsonString(RequestFor("campus", queries[0]), &body);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&] {
      httplib::Client http("127.0.0.1", server->http_port());
      http.set_keep_alive(true);
      while (!stop.load()) {
        auto res = http.Post("/v1/sites/campus:localize", body, "application/json");
        if (!res) return note_unexpected("HTTP transport: " + httplib::to_string(res.error()));
        if (res->status == 200) {
          ok.fetch_add(1);
        } else if (res->status == 503 && res->get_header_value("Retry-After") == "1" &&
                   res->body.find("\"RESOURCE_EXHAUSTED\"") != std::string::npos) {
          http_refused.fetch_add(1);
        } else {
          note_unexpected(std::to_string(res->status) + " " + res->body);
        }
      }
    });
    threads.emplace_back([&, t] {
      auto grpc = GrpcClientFor(*server);
      for (size_t i = t; !stop.load(); ++i) {
        auto r = grpc->Localize(RequestFor("campus", queries[i % queries.size()]));
        if (r.ok()) {
          ok.fetch_add(1);
        } else if (r.status().code() == StatusCode::kResourceExhausted) {
          grpc_refused.fetch_add(1);
        } else {
          note_unexpected(r.status().ToString());
        }
      }
    });
  }
  EXPECT_TRUE(testing::WaitFor(
      [&] { return http_refused.load() > 0 && grpc_refused.load() > 0 && ok.load() > 0; },
      std::chrono::seconds(120)));
  stop.store(true);
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(unexpected.load(), 0) << first_unexpected;
  httplib::Client http("127.0.0.1", server->http_port());
  auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_THAT(metrics->body, ::testing::ContainsRegex(R"(fabloc_rejected_total\{pool="localize"\} [1-9])"));
}

// A client that opens more calls on one connection than --grpc-max-streams allows waits on its own
// side until one ends: the server does not take them in (gRPC would hold every one in memory).
TEST(ServerIntegrationTest, AConnectionGetsNoMoreGrpcCallsInThanTheStreamLimit) {
  auto server = ServerProcess::Start({.args = {"--grpc-max-streams", "1"}});
  ASSERT_NE(server, nullptr);
  // Two connections: channels with their own subchannel pools do not share one.
  auto connect = [&] {
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
    return v1::Localizer::NewStub(
        grpc::CreateCustomChannel(server->grpc_target(), grpc::InsecureChannelCredentials(), args));
  };
  auto held = connect();
  auto other = connect();
  const v1::LocalizeRequest request = RequestFor("nowhere", Queries()[0]);
  auto localize = [&](v1::Localizer::Stub* stub, std::chrono::milliseconds within) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + within);
    v1::LocalizeResponse response;
    return stub->Localize(&context, request, &response).error_code();
  };
  constexpr std::chrono::milliseconds kAnswered(30000), kShort(500);
  // The first call also brings the client the connection's settings, the limit among them.
  ASSERT_EQ(localize(held.get(), kAnswered), grpc::StatusCode::NOT_FOUND);
  grpc::ClientContext train_context;
  train_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::TrainResponse trained;
  auto train = held->Train(&train_context, &trained);
  v1::TrainRequest header;
  header.mutable_header()->set_site("lobby");
  ASSERT_TRUE(train->Write(header));
  // The open Train stream is the connection's one call: another waits, here past its deadline,
  // while a second connection is answered.
  EXPECT_EQ(localize(held.get(), kShort), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_EQ(localize(other.get(), kAnswered), grpc::StatusCode::NOT_FOUND);
  train->WritesDone();
  const grpc::Status train_status = train->Finish();
  EXPECT_EQ(train_status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << train_status.error_message();
  EXPECT_EQ(localize(held.get(), kAnswered), grpc::StatusCode::NOT_FOUND);
}

TEST(ServerIntegrationTest, ReadyFileAndFlagsFromTheEnvironment) {
  // The environment fills flags the command line does not give; the queue shows in /metrics as
  // the localize pool's capacity.
  auto server = ServerProcess::Start({.env = {{"FABLOC_QUEUE", "7"}, {"FABLOC_THREADS", "1"}}});
  ASSERT_NE(server, nullptr);
  EXPECT_GT(server->grpc_port(), 0);
  EXPECT_GT(server->http_port(), 0);
  httplib::Client http("127.0.0.1", server->http_port());
  auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_THAT(metrics->body, HasSubstr("fabloc_queue_capacity{pool=\"localize\"} 7"));
  EXPECT_EQ(server->Stop(SIGINT), 0);
}

TEST(ServerIntegrationTest, APortInUseFailsTheStartInsteadOfSharingIt) {
  auto first = ServerProcess::Start({});
  ASSERT_NE(first, nullptr);
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"--http-addr", "127.0.0.1:" + std::to_string(first->http_port())},
        std::vector<std::string>{"--grpc-addr", first->grpc_target()}}) {
    auto second = ServerProcess::Start({.args = args, .wait_ready = false});
    ASSERT_NE(second, nullptr);
    ASSERT_TRUE(testing::WaitFor([&] { return second->Exited(); }, std::chrono::seconds(60)))
        << args[0] << "\n" << second->Log();
    EXPECT_EQ(second->Stop(), 1);
    EXPECT_THAT(second->Log(), HasSubstr(args[0] + " " + args[1] + ": cannot listen"));
  }
  httplib::Client http("127.0.0.1", first->http_port());
  auto health = http.Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
}

TEST(ServerIntegrationTest, RefusesToServeWithoutAuthOnANonLoopbackAddress) {
  auto server = ServerProcess::Start({.args = {"--http-addr", "0.0.0.0:0"}, .wait_ready = false});
  ASSERT_NE(server, nullptr);
  ASSERT_TRUE(testing::WaitFor([&] { return server->Exited(); }, std::chrono::seconds(60)));
  EXPECT_EQ(server->Stop(), 1);
  EXPECT_THAT(server->Log(), HasSubstr("--api-keys"));
}

}  // namespace
}  // namespace fabloc
