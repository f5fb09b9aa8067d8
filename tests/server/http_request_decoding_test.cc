// Tests of HTTP request decoding (server/http_request_decoding.h): localize bodies in both naming
// styles with the path's site, training bodies in the TrainBody, TrainRequest and CSV shapes with
// query options, and errors that name the field or parameter.
#include "server/http_request_decoding.h"

#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "server/proto_convert.h"

namespace fabloc::server {
namespace {

using ::testing::HasSubstr;

TEST(HttpRequestDecodingTest, LocalizeBodyInCamelAndSnakeCaseGivesTheSameRequest) {
  v1::LocalizeRequest camel, snake;
  ASSERT_TRUE(DecodeLocalizeRequest(
      R"({"readings":[{"bssid":"WAP001","rssiDbm":-61.5},{"bssid":"WAP002","rssiDbm":-70}],)"
      R"("topK":4,"answer":"ANSWER_MODE_TOP1"})", "campus", &camel).ok());
  ASSERT_TRUE(DecodeLocalizeRequest(
      R"({"site":"campus","readings":[{"bssid":"WAP001","rssi_dbm":-61.5},)"
      R"({"bssid":"WAP002","rssi_dbm":-70}],"top_k":4,"answer":2})", "campus", &snake).ok());
  EXPECT_EQ(camel.SerializeAsString(), snake.SerializeAsString());
  EXPECT_EQ(camel.site(), "campus") << "the path's site";
  ASSERT_EQ(camel.readings_size(), 2);
  EXPECT_EQ(camel.readings(0).bssid(), "WAP001");
  EXPECT_EQ(camel.readings(0).rssi_dbm(), -61.5);
  EXPECT_EQ(camel.top_k(), 4);
  EXPECT_EQ(camel.answer(), v1::ANSWER_MODE_TOP1);
}

TEST(HttpRequestDecodingTest, ASiteInTheBodyMustBeThePaths) {
  v1::LocalizeRequest request;
  Status s = DecodeLocalizeRequest(R"({"site":"other","readings":[]})", "campus", &request);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("site: 'other' differs from the site in the path, 'campus'"));
}

TEST(HttpRequestDecodingTest, AReadingWithoutRssiIsRefusedNamingIt) {
  v1::LocalizeRequest request;
  ASSERT_TRUE(DecodeLocalizeRequest(
      R"({"readings":[{"bssid":"WAP001","rssiDbm":-60},{"bssid":"WAP084"}]})", "campus", &request)
                  .ok());
  auto readings = ReadingsFromProto(request.readings(), "", false);
  ASSERT_FALSE(readings.ok());
  EXPECT_EQ(readings.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(readings.status().message(), HasSubstr("readings[1].rssi_dbm: missing"));
}

TEST(HttpRequestDecodingTest, AControlCharacterInAStringIsRefused) {
  v1::LocalizeRequest request;
  Status s = DecodeLocalizeRequest("{\"readings\":[{\"bssid\":\"WAP\x01\",\"rssiDbm\":-60}]}",
                                   "campus", &request);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("request body: not valid JSON"));
  EXPECT_THAT(s.message(), HasSubstr("U+0001"));
  EXPECT_THAT(s.message(), HasSubstr("readings[0].bssid"));
}

TEST(HttpRequestDecodingTest, TrainBodyWithQueryOptionsOverridingTheBodys) {
  TrainingInput input;
  QueryParams params = {{"seed", "9"}, {"fullGrid", "true"}};
  ASSERT_TRUE(DecodeTrainingInput(
      R"({"options":{"seed":"3","pzge":0.3,"pzgne":0.001},"scans":[)"
      R"({"readings":[{"bssid":"a","rssiDbm":-40}],"location":{"x":1,"y":2},"timestamp":"17"},)"
      R"({"readings":[{"bssid":"b","rssi_dbm":-50}],"location":{"floor":1},"user_id":3}]})",
      "application/json", params, "campus", &input).ok());
  EXPECT_EQ(input.site(), "campus");
  EXPECT_EQ(input.options().seed(), 9u);
  EXPECT_TRUE(input.options().full_grid());
  EXPECT_EQ(input.options().pzge(), 0.3);
  ASSERT_EQ(input.scans().size(), 2u);
  EXPECT_EQ(input.scans()[0].timestamp, 17);
  EXPECT_EQ(input.scans()[1].user_id, 3);
  EXPECT_EQ(input.scans()[1].readings[0].rssi_dbm, -50);
}

TEST(HttpRequestDecodingTest, TrainRequestShapedBodyIsAcceptedAndItsHeaderSiteChecked) {
  TrainingInput input;
  ASSERT_TRUE(DecodeTrainingInput(
      R"({"header":{"site":"campus","options":{"binWidthDbm":4}},"scans":[{"readings":[]}]})",
      "application/json", {}, "campus", &input).ok());
  EXPECT_EQ(input.options().bin_width_dbm(), 4);
  EXPECT_EQ(input.scans().size(), 1u);
  TrainingInput other;
  Status s = DecodeTrainingInput(R"({"header":{"site":"annex"}})", "application/json", {},
                                 "campus", &other);
  EXPECT_THAT(s.message(), HasSubstr("header.site: 'annex' differs"));
}

TEST(HttpRequestDecodingTest, TrainBodyErrorsNameTheScanAndField) {
  TrainingInput input;
  Status s = DecodeTrainingInput(R"({"scans":[{"readings":[]},{"readings":[{"bssid":"a"}]}]})",
                                 "application/json", {}, "campus", &input);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("scans[1].readings[0].rssi_dbm: missing"));
  TrainingInput control;
  s = DecodeTrainingInput("{\"scans\":[{\"readings\":[{\"bssid\":\"a\n\"}]}]}", "application/json",
                          {}, "campus", &control);
  EXPECT_THAT(s.message(), HasSubstr("raw control character U+000A"));
}

TEST(HttpRequestDecodingTest, CsvBodyTakesItsOptionsFromTheQuery) {
  TrainingInput input;
  QueryParams params = {{"pzge", "0.3"}, {"pzgne", "0.001"}, {"bin_width_dbm", "4"}};
  ASSERT_TRUE(DecodeTrainingInput(
      "WAP001,WAP002,LONGITUDE,LATITUDE,FLOOR,BUILDINGID,USERID,PHONEID\n"
      "-40,100,1,2,0,0,1,1\n-45,-60,3,4,1,0,2,1\n",
      "text/csv; charset=utf-8", params, "campus", &input).ok());
  EXPECT_EQ(input.options().bin_width_dbm(), 4);
  EXPECT_EQ(input.options().pzgne(), 0.001);
  ASSERT_EQ(input.scans().size(), 2u);
  EXPECT_EQ(input.scans()[0].readings.size(), 1u) << "100 is 'not heard'";
}

TEST(HttpRequestDecodingTest, CsvAccessPointColumnsPassTheReadingChecks) {
  // Found by fuzz_http_request_decoding: a header name of any length became a BSSID.
  const std::string long_name = "WAP" + std::string(62, '9');
  TrainingInput input;
  Status s = DecodeTrainingInput("WAP001," + long_name + ",LONGITUDE,LATITUDE,FLOOR,BUILDINGID,USERID,PHONEID\n"
                                 "-40,100,1,2,0,0,1,1\n-45,-60,3,4,1,0,2,1\n",
                                 "text/csv", {}, "campus", &input);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("request body (CSV), scan 2: reading.bssid: 65 bytes long"));
  EXPECT_TRUE(input.scans().empty());
  TrainingInput sixty_four;
  EXPECT_TRUE(DecodeTrainingInput("WAP001," + long_name.substr(1) +
                                      ",LONGITUDE,LATITUDE,FLOOR,BUILDINGID,USERID,PHONEID\n-45,-60,3,4,1,0,2,1\n",
                                  "text/csv", {}, "campus", &sixty_four).ok());
}

TEST(HttpRequestDecodingTest, QueryParameterErrorsNameTheParameter) {
  v1::TrainOptions options;
  Status s = TrainOptionsFromQuery({{"colour", "red"}}, &options);
  EXPECT_THAT(s.message(), HasSubstr("query parameter 'colour': not a training option"));
  s = TrainOptionsFromQuery({{"seed", "seven"}}, &options);
  EXPECT_THAT(s.message(), HasSubstr("query parameter 'seed': 'seven' is not a valid uint64"));
  s = TrainOptionsFromQuery({{"tune", "yes"}}, &options);
  EXPECT_THAT(s.message(), HasSubstr("'yes' is not a boolean"));
  s = TrainOptionsFromQuery({{"placesPerCluster", "2.5"}}, &options);
  EXPECT_THAT(s.message(), HasSubstr("query parameter 'placesPerCluster'"));
  ASSERT_TRUE(TrainOptionsFromQuery({{"places_per_cluster", "12"}, {"tune", "1"}}, &options).ok());
  EXPECT_EQ(options.places_per_cluster(), 12);
  EXPECT_TRUE(options.tune());
}

}  // namespace
}  // namespace fabloc::server
