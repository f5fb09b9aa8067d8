// Real-world request input against the real server, over both protocols where both apply: a
// reading without its RSSI is refused naming readings[i].rssi_dbm (it used to read as 0 dBm, the
// strongest possible reading); a raw control character inside a JSON string is refused with 400
// (RFC 8259); a localize body over its limit gets 413, not 400; and the direct JSON decoder and
// encoder give HTTP answers identical to gRPC's, in either field-naming style.
#include <grpcpp/grpcpp.h>

#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/client.h"
#include "client/proto_convert.h"
#include "fabloc/v1/localizer.grpc.pb.h"
#include "server/proto_json.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_process.h"
#include "tests/testing/synthetic_site.h"

namespace fabloc {
namespace {

using ::testing::HasSubstr;
using testing::HttpAnswer;
using testing::HttpCall;

constexpr char kSite[] = "campus";
constexpr char kLocalizePath[] = "/v1/sites/campus:localize";

class RequestDecodingIntegrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = testing::ServerProcess::Start({}).release();
    ASSERT_NE(server_, nullptr);
    client::ClientOptions options;
    options.address = server_->grpc_target();
    options.timeout = std::chrono::seconds(60);
    auto grpc = client::NewClient(client::Protocol::kGrpc, options);
    ASSERT_TRUE(grpc.ok()) << grpc.status().ToString();
    scans_ = new std::vector<LabelledScan>(testing::MakeSyntheticSite(
        {.buildings = 1, .floors = 2, .aps_per_floor = 6, .locations_per_floor = 5,
         .scans_per_location = 3, .users = 3, .seed = 5}));
    client::TrainCall call;
    call.site = kSite;
    call.options.set_pzge(0.3135);
    call.options.set_pzgne(0.0004);
    auto trained = (*grpc)->Train(call, *scans_);
    ASSERT_TRUE(trained.ok()) << trained.status().ToString() << "\n" << server_->Log();
  }
  static void TearDownTestSuite() {
    delete server_;
    delete scans_;
    server_ = nullptr;
  }
  void SetUp() override { ASSERT_NE(server_, nullptr); }

  static HttpAnswer Post(const std::string& body) {
    return HttpCall(server_->http_base(), "POST", kLocalizePath, body);
  }
  static grpc::Status GrpcLocalize(const v1::LocalizeRequest& request, v1::LocalizeResponse* out) {
    auto stub = v1::Localizer::NewStub(
        grpc::CreateChannel(server_->grpc_target(), grpc::InsecureChannelCredentials()));
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    return stub->Localize(&context, request, out);
  }
  static v1::LocalizeRequest Scan(size_t index) {
    v1::LocalizeRequest request;
    request.set_site(kSite);
    request.set_top_k(3);
    for (const Reading& r : (*scans_)[index].readings) client::ToProto(r, request.add_readings());
    return request;
  }

  static testing::ServerProcess* server_;
  static std::vector<LabelledScan>* scans_;
};

testing::ServerProcess* RequestDecodingIntegrationTest::server_ = nullptr;
std::vector<LabelledScan>* RequestDecodingIntegrationTest::scans_ = nullptr;

TEST_F(RequestDecodingIntegrationTest, AReadingWithoutRssiIsRefusedOverBothProtocols) {
  const HttpAnswer http = Post(R"({"readings":[{"bssid":"ap-0-0-1","rssiDbm":-60},{"bssid":"ap-0-0-0"}]})");
  EXPECT_EQ(http.status, 400) << http.body;
  EXPECT_EQ(http.error_code, "INVALID_ARGUMENT");
  EXPECT_THAT(http.error_message, HasSubstr("readings[1].rssi_dbm"));
  const HttpAnswer alone = Post(R"({"readings":[{"bssid":"ap-0-0-0"}]})");
  EXPECT_EQ(alone.status, 400);
  EXPECT_THAT(alone.error_message, HasSubstr("readings[0].rssi_dbm"));

  v1::LocalizeRequest request = Scan(4);
  request.mutable_readings(0)->clear_rssi_dbm();
  v1::LocalizeResponse response;
  const grpc::Status status = GrpcLocalize(request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(status.error_message(), HasSubstr("readings[0].rssi_dbm"));
  // 0 dBm given explicitly is a reading like any other.
  request.mutable_readings(0)->set_rssi_dbm(0);
  EXPECT_TRUE(GrpcLocalize(request, &response).ok());
}

TEST_F(RequestDecodingIntegrationTest, AMissingRssiInATrainingScanIsRefusedOverBothProtocols) {
  const HttpAnswer http = HttpCall(
      server_->http_base(), "POST", "/v1/sites/fresh:train",
      R"({"options":{"pzge":0.3,"pzgne":0.001},"scans":[{"readings":[{"bssid":"a","rssiDbm":-50}]},)"
      R"({"readings":[{"bssid":"a","rssiDbm":-50},{"bssid":"b"}]}]})");
  EXPECT_EQ(http.status, 400) << http.body;
  EXPECT_THAT(http.error_message, HasSubstr("scans[1].readings[1].rssi_dbm"));

  client::ClientOptions options;
  options.address = server_->grpc_target();
  auto grpc = client::NewClient(client::Protocol::kGrpc, options);
  ASSERT_TRUE(grpc.ok());
  v1::TrainRequest header;
  header.mutable_header()->set_site("fresh");
  v1::TrainRequest batch;
  batch.add_scans()->add_readings()->set_bssid("a");
  auto stub = v1::Localizer::NewStub(
      grpc::CreateChannel(server_->grpc_target(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  v1::TrainResponse response;
  auto writer = stub->Train(&context, &response);
  writer->Write(header);
  writer->Write(batch);
  writer->WritesDone();
  const grpc::Status status = writer->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(status.error_message(), HasSubstr("scans[0].readings[0].rssi_dbm"));
}

TEST_F(RequestDecodingIntegrationTest, ARawControlCharacterInAJsonStringIsRefused) {
  for (const char c : {'\x00', '\x01', '\x09', '\x0a', '\x1f'}) {
    std::string body = R"({"readings":[{"bssid":"ap-0-0-0)";
    body.push_back(c);
    body += R"(","rssiDbm":-60}]})";
    const HttpAnswer answer = Post(body);
    EXPECT_EQ(answer.status, 400) << static_cast<int>(c) << ": " << answer.body;
    EXPECT_EQ(answer.error_code, "INVALID_ARGUMENT");
    EXPECT_THAT(answer.error_message, HasSubstr("control character"));
  }
  // The same character escaped is valid JSON: it is then an unknown access point, not an error.
  const HttpAnswer escaped =
      Post(R"({"readings":[{"bssid":"ap-0-0-0\u0001","rssiDbm":-60},{"bssid":"ap-0-0-1","rssiDbm":-60}]})");
  EXPECT_EQ(escaped.status, 200) << escaped.body;
  // Training bodies are read by the same decoder.
  const HttpAnswer train = HttpCall(server_->http_base(), "POST", "/v1/sites/fresh:train",
                                    "{\"scans\":[{\"readings\":[{\"bssid\":\"a\tb\",\"rssiDbm\":-5}]}]}");
  EXPECT_EQ(train.status, 400) << train.body;
  EXPECT_THAT(train.error_message, HasSubstr("control character U+0009"));
}

TEST_F(RequestDecodingIntegrationTest, AnOversizedLocalizeBodyGets413) {
  // Valid JSON just over the 1 MiB localize limit (far under --max-body-bytes).
  std::string body = R"({"readings":[{"bssid":"ap-0-0-0","rssiDbm":-60}])";
  body += std::string((1u << 20) + 16 - body.size(), ' ');
  body += "}";
  const HttpAnswer answer = Post(body);
  EXPECT_EQ(answer.status, 413) << answer.body.substr(0, 300);
  EXPECT_TRUE(answer.error_body) << answer.body.substr(0, 300);
  EXPECT_THAT(answer.error_message, HasSubstr("at most 1048576"));
  // One byte under the limit is answered.
  std::string fits = R"({"readings":[{"bssid":"ap-0-0-0","rssiDbm":-60}])";
  fits += std::string((1u << 20) - 1 - fits.size(), ' ');
  fits += "}";
  EXPECT_EQ(Post(fits).status, 200);
}

TEST_F(RequestDecodingIntegrationTest, HttpAnswersEqualGrpcAnswersInEitherNamingStyle) {
  for (size_t index : {0u, 7u, 22u}) {
    const v1::LocalizeRequest request = Scan(index);
    v1::LocalizeResponse over_grpc;
    ASSERT_TRUE(GrpcLocalize(request, &over_grpc).ok());
    std::string camel = server::ProtoToJson(request);
    std::string snake = R"({"site":"campus","top_k":3,"answer":"ANSWER_MODE_UNSPECIFIED","readings":[)";
    for (int i = 0; i < request.readings_size(); ++i) {
      snake += (i ? "," : "") + nlohmann::json({{"bssid", request.readings(i).bssid()},
                                                 {"rssi_dbm", request.readings(i).rssi_dbm()}}).dump();
    }
    snake += "]}";
    for (const std::string& body : {camel, snake}) {
      const HttpAnswer answer = Post(body);
      ASSERT_EQ(answer.status, 200) << answer.body;
      EXPECT_THAT(answer.body, HasSubstr("\"modelVersion\""));
      EXPECT_THAT(answer.body, HasSubstr("\"newPlaceProbability\""));
      v1::LocalizeResponse over_http;
      ASSERT_TRUE(server::ParseProtoJson(answer.body, "answer", &over_http).ok()) << answer.body;
      EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(over_grpc, over_http))
          << over_grpc.ShortDebugString() << "\n" << answer.body;
    }
  }
}

}  // namespace
}  // namespace fabloc
