// ListPlaces over HTTP (GET /v1/sites/{site}/places) and gRPC against the real server: pages cover
// every place once and agree between protocols, tokens and sizes are validated (400 naming the
// field), a retrain invalidates old tokens, and the RPC has GetSite's authorization.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fabloc/v1/localizer.grpc.pb.h"
#include "tests/testing/api_keys.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_process.h"
#include "tests/testing/uji_subset.h"

namespace fabloc::server {
namespace {

constexpr const char* kSite = "lab";

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Trains kSite over HTTP from `rows` rows of the bundled data; returns the model version.
std::string TrainSite(const testing::ServerProcess& server, size_t rows, size_t skip,
                      const std::string& authorization = "") {
  testing::ScopedTempDir dir("fabloc-places");
  const std::string csv = dir.path() + "/lab.csv";
  EXPECT_TRUE(testing::WriteUjiSubset(csv, rows, skip));
  testing::HttpCallOptions options;
  options.content_type = "text/csv";
  options.authorization = authorization;
  const testing::HttpAnswer trained = testing::HttpCall(
      server.http_base(), "POST",
      std::string("/v1/sites/") + kSite + ":train?pzge=" + std::to_string(testing::kTestPzge) +
          "&pzgne=" + std::to_string(testing::kTestPzgne),
      ReadFile(csv), options);
  EXPECT_EQ(trained.status, 200) << trained;
  if (trained.status != 200) return "";
  return nlohmann::json::parse(trained.body)["site"]["modelVersion"].get<std::string>();
}

testing::HttpAnswer GetPlaces(const testing::ServerProcess& server, const std::string& query,
                              const std::string& authorization = "") {
  testing::HttpCallOptions options;
  options.authorization = authorization;
  return testing::HttpCall(server.http_base(), "GET", std::string("/v1/sites/") + kSite + "/places" + query, "",
                           options);
}

uint32_t SitePlaces(const testing::ServerProcess& server) {
  const testing::HttpAnswer site = testing::HttpCall(server.http_base(), "GET", std::string("/v1/sites/") + kSite);
  EXPECT_EQ(site.status, 200) << site;
  return nlohmann::json::parse(site.body)["places"].get<uint32_t>();
}

TEST(ListPlacesTest, HttpPagesCoverEveryPlaceOnceAndMatchGrpc) {
  auto server = testing::ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  const std::string version = TrainSite(*server, 400, 0);
  const uint32_t total = SitePlaces(*server);
  ASSERT_GT(total, 20u);

  std::vector<nlohmann::json> http_places;
  std::string token;
  int pages = 0;
  do {
    const testing::HttpAnswer page = GetPlaces(*server, "?pageSize=7" + (token.empty() ? "" : "&pageToken=" + token));
    ASSERT_EQ(page.status, 200) << page;
    const nlohmann::json body = nlohmann::json::parse(page.body);
    EXPECT_EQ(body["modelVersion"], version);
    EXPECT_EQ(body["totalSize"].get<uint32_t>(), total);
    EXPECT_LE(body["places"].size(), 7u);
    for (const nlohmann::json& p : body["places"]) http_places.push_back(p);
    token = body["nextPageToken"].get<std::string>();
    ++pages;
    ASSERT_LE(pages, 1000) << "the listing never ends";
  } while (!token.empty());
  ASSERT_EQ(http_places.size(), total);
  EXPECT_EQ(pages, static_cast<int>((total + 6) / 7));
  for (uint32_t i = 0; i < total; ++i) {
    EXPECT_EQ(http_places[i]["placeId"].get<uint32_t>(), i);
    EXPECT_TRUE(http_places[i]["location"].contains("x")) << http_places[i];
  }

  // gRPC with the default page size: one page, the same places.
  auto stub = v1::Localizer::NewStub(grpc::CreateChannel(server->grpc_target(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  v1::ListPlacesRequest request;
  request.set_site(kSite);
  v1::ListPlacesResponse response;
  ASSERT_TRUE(stub->ListPlaces(&context, request, &response).ok());
  ASSERT_EQ(response.places_size(), static_cast<int>(total));
  EXPECT_TRUE(response.next_page_token().empty());
  EXPECT_EQ(response.model_version(), version);
  for (uint32_t i = 0; i < total; ++i) {
    const v1::Place& p = response.places(static_cast<int>(i));
    EXPECT_EQ(p.place_id(), i);
    EXPECT_DOUBLE_EQ(p.location().x(), http_places[i]["location"]["x"].get<double>());
    EXPECT_DOUBLE_EQ(p.location().y(), http_places[i]["location"]["y"].get<double>());
    EXPECT_EQ(p.location().floor(), http_places[i]["location"].value("floor", 0));
  }

  // A localize answer's matches name places by these ids, at these locations.
  const testing::HttpAnswer answer = testing::HttpCall(
      server->http_base(), "POST", std::string("/v1/sites/") + kSite + ":localize",
      R"({"readings": [{"bssid": "WAP007", "rssiDbm": -70}, {"bssid": "WAP008", "rssiDbm": -60}], "topK": 3})");
  ASSERT_EQ(answer.status, 200) << answer;
  const nlohmann::json localized = nlohmann::json::parse(answer.body);
  ASSERT_FALSE(localized["matches"].empty()) << answer;
  for (const nlohmann::json& m : localized["matches"]) {
    const uint32_t id = m["placeId"].get<uint32_t>();
    ASSERT_LT(id, total);
    EXPECT_EQ(m["location"], http_places[id]["location"]);
  }
}

TEST(ListPlacesTest, BadPageSizeOrTokenIsRefusedNamingTheField) {
  auto server = testing::ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  const std::string version = TrainSite(*server, 200, 0);
  struct Case {
    std::string query, field;
  };
  for (const Case& c : std::vector<Case>{{"?pageSize=-1", "page_size"},
                                         {"?pageSize=ten", "pageSize"},
                                         {"?page_size=", "page_size"},
                                         {"?pageToken=not-a-token", "page_token"},
                                         {"?pageToken=%2F%2F%2F", "page_token"},
                                         {"?pageSize=5&orderBy=x", "orderBy"}}) {
    const testing::HttpAnswer a = GetPlaces(*server, c.query);
    EXPECT_EQ(a.status, 400) << c.query << ": " << a;
    EXPECT_EQ(a.error_code, "INVALID_ARGUMENT") << c.query;
    EXPECT_NE(a.error_message.find(c.field), std::string::npos) << c.query << ": " << a.error_message;
  }
  // A huge page size is served at the cap, not refused.
  EXPECT_EQ(GetPlaces(*server, "?pageSize=2000000000").status, 200);

  // A token from the first model is refused once a retrain replaced it.
  const testing::HttpAnswer first = GetPlaces(*server, "?pageSize=3");
  ASSERT_EQ(first.status, 200) << first;
  const std::string token = nlohmann::json::parse(first.body)["nextPageToken"].get<std::string>();
  ASSERT_FALSE(token.empty());
  EXPECT_EQ(GetPlaces(*server, "?pageSize=3&pageToken=" + token).status, 200);
  const std::string second = TrainSite(*server, 200, 200);
  ASSERT_NE(second, version);
  const testing::HttpAnswer stale = GetPlaces(*server, "?pageSize=3&pageToken=" + token);
  EXPECT_EQ(stale.status, 400) << stale;
  EXPECT_NE(stale.error_message.find("page_token"), std::string::npos) << stale.error_message;
  EXPECT_NE(stale.error_message.find(version), std::string::npos) << stale.error_message;

  // Unknown sites are 404; the gRPC side validates the same way.
  EXPECT_EQ(testing::HttpCall(server->http_base(), "GET", "/v1/sites/nowhere/places").status, 404);
  auto stub = v1::Localizer::NewStub(grpc::CreateChannel(server->grpc_target(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  v1::ListPlacesRequest request;
  request.set_site(kSite);
  request.set_page_token("garbage");
  v1::ListPlacesResponse response;
  const grpc::Status status = stub->ListPlaces(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("page_token"), std::string::npos) << status.error_message();
}

TEST(ListPlacesTest, NeedsAKeyLikeGetSite) {
  testing::ScopedTempDir dir("fabloc-places-keys");
  const std::string keys = dir.path() + "/keys.json";
  testing::WriteFileAtomically(
      keys, "{\"keys\": [" + testing::KeyJson("viewer", "view-token", "localize", R"(["other-site"])") + ", " +
                testing::KeyJson("ops", "admin-token", "admin", R"(["*"])") + "]}");
  testing::ServerProcessOptions options;
  options.args = {"--api-keys", keys};
  auto server = testing::ServerProcess::Start(options);
  ASSERT_NE(server, nullptr);
  ASSERT_FALSE(TrainSite(*server, 200, 0, "Bearer admin-token").empty());
  EXPECT_EQ(GetPlaces(*server, "").status, 401);
  EXPECT_EQ(GetPlaces(*server, "", "Bearer wrong").status, 401);
  // GetSite asks for any valid key, whatever its sites: so does ListPlaces.
  testing::HttpCallOptions viewer;
  viewer.authorization = "Bearer view-token";
  EXPECT_EQ(testing::HttpCall(server->http_base(), "GET", std::string("/v1/sites/") + kSite, "", viewer).status, 200);
  EXPECT_EQ(GetPlaces(*server, "", "Bearer view-token").status, 200);
}

}  // namespace
}  // namespace fabloc::server
