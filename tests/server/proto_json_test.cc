// Tests of ProtoJson (server/proto_json.h) against protobuf's own JSON util as the reference of the
// proto3 JSON mapping: what it prints reads back, as the same values, through protobuf; what
// protobuf accepts it reads into the same message; and what RFC 8259 forbids it refuses, naming
// the field.
#include "server/proto_json.h"

#include <google/protobuf/util/json_util.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "fabloc/v1/localizer.pb.h"

namespace fabloc::server {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

std::string ProtobufJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.always_print_primitive_fields = true;
  std::string out;
  EXPECT_TRUE(google::protobuf::util::MessageToJsonString(message, &out, options).ok());
  return out;
}

template <typename M>
M ProtobufParse(const std::string& json) {
  M message;
  auto s = google::protobuf::util::JsonStringToMessage(json, &message);
  EXPECT_TRUE(s.ok()) << s.ToString() << " in " << json;
  return message;
}

template <typename M>
M Parse(const std::string& json) {
  M message;
  Status s = ParseProtoJson(json, "request body", &message);
  EXPECT_TRUE(s.ok()) << s.ToString() << " in " << json;
  return message;
}

template <typename M>
Status ParseError(const std::string& json) {
  M message;
  return ParseProtoJson(json, "request body", &message);
}

// Byte for byte (no maps, so serializing is deterministic): doubles exactly, NaN equal to NaN.
::testing::AssertionResult Same(const google::protobuf::Message& a,
                                const google::protobuf::Message& b) {
  if (a.SerializeAsString() == b.SerializeAsString()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << a.ShortDebugString() << "\nvs\n" << b.ShortDebugString();
}

v1::LocalizeResponse FullResponse() {
  v1::LocalizeResponse r;
  r.set_site("campus");
  r.set_model_version("000042");
  r.mutable_location()->set_building(2);
  r.mutable_location()->set_floor(-1);
  r.mutable_location()->set_x(-7355.123456789012);
  r.mutable_location()->set_y(4.8648e6);
  r.set_confidence(0.1);
  r.set_new_place_probability(1e-300);
  r.set_unknown_bssids(3);
  r.set_known_readings(17);
  for (int i = 0; i < 3; ++i) {
    v1::PlaceMatch* m = r.add_matches();
    m->set_place_id(4000000000u - i);
    m->set_probability(1.0 / (i + 3));
    m->set_log_likelihood(-1234.5 * (i + 1));
    m->mutable_location()->set_x(i);
  }
  return r;
}

TEST(ProtoJsonTest, PrintsWhatProtobufPrintsValueForValue) {
  v1::Site site;
  site.set_name("campus \"quoted\" \\ \n\t\x01 caf\xc3\xa9");
  site.set_state(v1::Site::SERVING);
  site.set_memory_bytes(18446744073709551615ull);
  site.set_pzge(0.57);
  v1::LocalizeResponse empty;
  for (const google::protobuf::Message* m :
       std::vector<const google::protobuf::Message*>{&site, &empty}) {
    EXPECT_EQ(nlohmann::json::parse(ProtoToJson(*m)), nlohmann::json::parse(ProtobufJson(*m)))
        << ProtoToJson(*m);
  }
  const v1::LocalizeResponse full = FullResponse();
  EXPECT_EQ(nlohmann::json::parse(ProtoToJson(full)), nlohmann::json::parse(ProtobufJson(full)));
  // And protobuf reads it back to the identical message, doubles bit for bit.
  EXPECT_TRUE(Same(ProtobufParse<v1::LocalizeResponse>(ProtoToJson(full)), full));
}

TEST(ProtoJsonTest, OutputIsLowerCamelCaseWithEveryPrimitiveAndInt64AsString) {
  v1::Site site;
  const nlohmann::json out = nlohmann::json::parse(ProtoToJson(site));
  EXPECT_TRUE(out.contains("modelVersion"));
  EXPECT_TRUE(out.contains("accessPoints"));
  EXPECT_FALSE(out.contains("model_version"));
  EXPECT_EQ(out["state"], "STATE_UNSPECIFIED");
  EXPECT_EQ(out["memoryBytes"], "0");
  v1::LocalizeResponse response;
  const nlohmann::json r = nlohmann::json::parse(ProtoToJson(response));
  EXPECT_EQ(r["matches"], nlohmann::json::array());
  EXPECT_FALSE(r.contains("location")) << "an unset message is left out";
}

TEST(ProtoJsonTest, NonFiniteDoublesPrintAsTheirNames) {
  v1::Location l;
  l.set_x(std::numeric_limits<double>::quiet_NaN());
  l.set_y(-std::numeric_limits<double>::infinity());
  const std::string json = ProtoToJson(l);
  EXPECT_THAT(json, HasSubstr("\"x\":\"NaN\""));
  EXPECT_THAT(json, HasSubstr("\"y\":\"-Infinity\""));
  v1::Location back = Parse<v1::Location>(json);
  EXPECT_TRUE(std::isnan(back.x()));
  EXPECT_EQ(back.y(), -std::numeric_limits<double>::infinity());
}

TEST(ProtoJsonTest, ReadsWhatProtobufReads) {
  const std::vector<std::string> documents = {
      R"({"site":"a","readings":[{"bssid":"WAP001","rssiDbm":-60.5}],"topK":3,"answer":"ANSWER_MODE_TOP1"})",
      R"({"site":"a","readings":[{"bssid":"WAP001","rssi_dbm":-60.5}],"top_k":3,"answer":2})",
      R"({"readings":[{"bssid":"W\u00e9\ud83d\ude00\n\"x\"","rssiDbm":"-6.5e1"}],"topK":"7"})",
      R"( { "readings" : [ ] , "topK" : 1e2 , "site" : null } )",
      R"({"readings":[{"bssid":"a","rssiDbm":"NaN"},{"bssid":"b","rssiDbm":"-Infinity"}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":0}]})",
  };
  for (const std::string& json : documents) {
    EXPECT_TRUE(Same(Parse<v1::LocalizeRequest>(json), ProtobufParse<v1::LocalizeRequest>(json)))
        << json;
  }
  const std::string train =
      R"({"site":"c","options":{"binWidthDbm":5,"seed":"18446744073709551615","tune":true},)"
      R"("scans":[{"readings":[],"location":{"building":1,"floor":-2,"x":1.5,"y":-2},)"
      R"("user_id":-1,"phoneId":2,"timestamp":"-9223372036854775808"},{"timestamp":1371713733}]})";
  EXPECT_TRUE(Same(Parse<v1::TrainBody>(train), ProtobufParse<v1::TrainBody>(train)));
}

TEST(ProtoJsonTest, EveryFieldIsReadByItsProtoAndItsJsonName) {
  // Walks the descriptor, so fields added to the request later are covered too.
  const google::protobuf::Descriptor* d = v1::LocalizeRequest::descriptor();
  for (int i = 0; i < d->field_count(); ++i) {
    const google::protobuf::FieldDescriptor* f = d->field(i);
    std::string value;
    switch (f->cpp_type()) {
      case google::protobuf::FieldDescriptor::CPPTYPE_STRING: value = "\"x\""; break;
      case google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE: value = f->is_repeated() ? "[{}]" : "{}"; break;
      case google::protobuf::FieldDescriptor::CPPTYPE_BOOL: value = "true"; break;
      default: value = "1";
    }
    for (const std::string& name : {f->name(), f->json_name()}) {
      v1::LocalizeRequest request;
      const std::string json = "{\"" + name + "\":" + value + "}";
      ASSERT_TRUE(ParseProtoJson(json, "body", &request).ok()) << json;
      const google::protobuf::Reflection* r = request.GetReflection();
      EXPECT_TRUE(f->is_repeated() ? r->FieldSize(request, f) == 1 : r->HasField(request, f))
          << json;
      EXPECT_TRUE(Same(request, ProtobufParse<v1::LocalizeRequest>(json))) << json;
    }
  }
}

TEST(ProtoJsonTest, AMissingOptionalRssiStaysAbsent) {
  const auto request = Parse<v1::LocalizeRequest>(R"({"readings":[{"bssid":"a"},{"bssid":"b","rssiDbm":null},{"bssid":"c","rssiDbm":0}]})");
  ASSERT_EQ(request.readings_size(), 3);
  EXPECT_FALSE(request.readings(0).has_rssi_dbm());
  EXPECT_FALSE(request.readings(1).has_rssi_dbm());
  EXPECT_TRUE(request.readings(2).has_rssi_dbm());
  EXPECT_THAT(ProtoToJson(request), HasSubstr(R"({"bssid":"a"})"));
  EXPECT_THAT(ProtoToJson(request), HasSubstr(R"({"bssid":"c","rssiDbm":0})"));
}

TEST(ProtoJsonTest, ErrorsNameTheField) {
  struct Case {
    std::string json;
    std::string names;
  };
  const std::vector<Case> cases = {
      {R"({"readings":[{"bssid":"a","rssiDbm":-1},{"bssid":"b","rssiDbm":"loud"}]})", "readings[1].rssi_dbm"},
      {R"({"readings":[{"bssid":5}]})", "readings[0].bssid: expected a string, got a number"},
      {R"({"readings":{}})", "readings: expected a list"},
      {R"({"topK":2.5})", "top_k: 2.5 is not an integer"},
      {R"({"topK":99999999999})", "top_k: 99999999999 is out of range"},
      {R"({"topK":"-2147483649"})", "top_k: -2147483649 is out of range"},
      {R"({"topK":true})", "top_k: expected a number"},
      {R"({"answer":"ANSWER_MODE_BEST"})", "answer: 'ANSWER_MODE_BEST' is not a value of AnswerMode"},
      {R"({"readings":[{"bssid":"a","rssiDbm":-1e999}]})", "readings[0].rssi_dbm"},
      {R"({"colour":"red"})", "unknown field 'colour' in LocalizeRequest"},
      {R"({"readings":[{"bssid":"a","volume":1}]})", "unknown field 'volume' in readings[0]"},
      {R"({"topK":1,"top_k":2})", "top_k: given twice"},
      {R"({"readings":[null]})", "readings[0]: null is not allowed in a list"},
  };
  for (const Case& c : cases) {
    Status s = ParseError<v1::LocalizeRequest>(c.json);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.json;
    EXPECT_THAT(s.message(), StartsWith("request body: ")) << c.json;
    EXPECT_THAT(s.message(), HasSubstr(c.names)) << c.json;
  }
  Status s = ParseError<v1::TrainBody>(R"({"scans":[{},{"timestamp":"12x"}]})");
  EXPECT_THAT(s.message(), HasSubstr("scans[1].timestamp: '12x' is not an integer"));
  s = ParseError<v1::TrainBody>(R"({"options":{"seed":-1}})");
  EXPECT_THAT(s.message(), HasSubstr("options.seed: -1 is out of range"));
}

TEST(ProtoJsonTest, RefusesWhatRfc8259Forbids) {
  const std::vector<std::string> invalid = {
      std::string("{\"site\":\"a\x01\"}"),             // raw control character
      std::string("{\"site\":\"a\0b\"}", 11),          // raw NUL
      std::string("{\"site\":\"a\tb\"}"),              // raw tab inside a string
      std::string("{\"site\":\"\xff\"}"),              // invalid UTF-8
      std::string("{\"site\":\"\xc0\xaf\"}"),          // overlong UTF-8
      std::string("{\"site\":\"\xed\xa0\x80\"}"),      // an encoded surrogate
      R"({"site":"\ud800"})",                          // a lone surrogate escape
      R"({"site":"\x41"})",                            // not a JSON escape
      R"({"topK":01})",                                // leading zero
      R"({"topK":+1})", R"({"topK":1.})", R"({"topK":.5})", R"({'topK':1})",
      R"({"topK":1,})", R"({"topK":1} x)", R"({"topK" 1})", "[]", "\"a\"", "{", "nul",
  };
  for (const std::string& json : invalid) {
    Status s = ParseError<v1::LocalizeRequest>(json);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << json;
    EXPECT_THAT(s.message(), StartsWith("request body: ")) << json;
  }
  EXPECT_THAT(ParseError<v1::LocalizeRequest>("{\"site\":\"a\x1f\"}").message(),
              HasSubstr("raw control character U+001F"));
  EXPECT_THAT(ParseError<v1::LocalizeRequest>(R"({"readings":[{"bssid":"a)" "\n" R"("}]})").message(),
              HasSubstr("(in readings[0].bssid)"));
}

TEST(ProtoJsonTest, EmptyInputIsAnEmptyObject) {
  v1::LocalizeRequest request;
  EXPECT_TRUE(ParseProtoJson("", "body", &request).ok());
  EXPECT_TRUE(ParseProtoJson(" \n\t", "body", &request).ok());
  EXPECT_EQ(request.ByteSizeLong(), 0u);
}

}  // namespace
}  // namespace fabloc::server
