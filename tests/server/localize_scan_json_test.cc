// Tests of the lean localize body reader (server/localize_scan_json.h) against the general one
// (DecodeLocalizeRequest, then the service's conversions): the common shapes are read by the lean
// reader and exactly as the general one reads them; every other body, valid or not, is handed back;
// and no mutation of a body makes the lean reader accept what the general one reads differently.
#include "server/localize_scan_json.h"

#include <cstring>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "server/http_request_decoding.h"
#include "server/proto_convert.h"

namespace fabloc::server {
namespace {

constexpr char kSite[] = "campus";

// What the general path makes of `body`: decoded, then converted as the service converts it; none
// when either refuses it.
std::optional<LocalizeScan> GeneralScan(const std::string& body) {
  v1::LocalizeRequest request;
  if (!DecodeLocalizeRequest(body, kSite, &request).ok()) return std::nullopt;
  StatusOr<LocalizeOptions> options = LocalizeOptionsFromProto(request);
  StatusOr<std::vector<Reading>> readings = ReadingsFromProto(request.readings(), "", false);
  if (!options.ok() || !readings.ok()) return std::nullopt;
  LocalizeScan scan;
  scan.site = request.site();
  scan.readings = std::move(*readings);
  scan.options = *options;
  scan.track_token = request.track_token();
  scan.timestamp_ms = request.timestamp_ms();
  return scan;
}

// Equal down to the bits of every RSSI (-0 and 0 differ).
void ExpectSameScan(const LocalizeScan& lean, const LocalizeScan& general, const std::string& body) {
  EXPECT_EQ(lean.site, general.site) << body;
  ASSERT_EQ(lean.readings.size(), general.readings.size()) << body;
  for (size_t i = 0; i < lean.readings.size(); ++i) {
    EXPECT_EQ(lean.readings[i].bssid, general.readings[i].bssid) << body;
    EXPECT_EQ(std::memcmp(&lean.readings[i].rssi_dbm, &general.readings[i].rssi_dbm, sizeof(double)), 0)
        << body << ": reading " << i << " " << lean.readings[i].rssi_dbm << " against "
        << general.readings[i].rssi_dbm;
  }
  EXPECT_EQ(lean.options.answer, general.options.answer) << body;
  EXPECT_EQ(lean.options.top_k, general.options.top_k) << body;
  EXPECT_EQ(lean.track_token, general.track_token) << body;
  EXPECT_EQ(lean.timestamp_ms, general.timestamp_ms) << body;
}

TEST(LocalizeScanJsonTest, CommonBodiesAreReadAsTheGeneralDecoderReadsThem) {
  const std::vector<std::string> bodies = {
      R"({"readings":[{"bssid":"WAP001","rssiDbm":-61.5},{"bssid":"WAP002","rssiDbm":-70}]})",
      R"({"site":"campus","readings":[{"rssi_dbm":-61.5,"bssid":"WAP001"}],"top_k":4,"answer":2})",
      R"({"readings":[{"bssid":"aa:bb:cc:dd:ee:ff:00","rssiDbm":-1e1}],"topK":1000,)"
      R"("answer":"ANSWER_MODE_TOP1"})",
      R"({"readings":[{"bssid":"a","rssiDbm":-0}],"answer":"ANSWER_MODE_POSTERIOR","topK":0})",
      R"({"readings":[{"bssid":"a","rssiDbm":-0.0},{"bssid":"b","rssiDbm":-200},{"bssid":"c","rssiDbm":0}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-6.25E+1}],"trackToken":"abc.DEF-_=","timestampMs":"1700000000123"})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60.123456789012345}],"track_token":"","timestamp_ms":-5})",
      R"({"site":"","readings":[{"bssid":"a","rssiDbm":-60}],"answer":0})",
      " \t\r\n{ \"readings\" : [ { \"bssid\" : \"WAP 1\" , \"rssiDbm\" : -60 } ] , \"topK\" : 3 } \n",
  };
  for (const std::string& body : bodies) {
    std::optional<LocalizeScan> general = GeneralScan(body);
    ASSERT_TRUE(general.has_value()) << "the general decoder accepts " << body;
    LocalizeScan lean;
    ASSERT_TRUE(DecodeLocalizeScan(body, kSite, &lean)) << "the lean reader takes " << body;
    ExpectSameScan(lean, *general, body);
    EXPECT_EQ(lean.site, kSite);
  }
}

TEST(LocalizeScanJsonTest, OtherBodiesAreHandedBackWhetherValidOrNot) {
  // Valid in the proto3 JSON mapping, but not the common shape: the general decoder reads them.
  const std::vector<std::string> valid = {
      R"({"readings":[{"bssid":"WAP\u0031","rssiDbm":-60}]})",
      R"({"readings":[{"bssid":"caf)" "\xc3\xa9" R"(","rssiDbm":-60}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":"-60"}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"topK":"3"})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"topK":3.0})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"timestampMs":1e3})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"answer":null})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"site":null})",
  };
  for (const std::string& body : valid) {
    LocalizeScan lean;
    EXPECT_FALSE(DecodeLocalizeScan(body, kSite, &lean)) << body;
    EXPECT_TRUE(GeneralScan(body).has_value()) << "the general decoder still reads " << body;
  }
  // Refused by the general path (the decoder or the service's checks), which words the error.
  const std::vector<std::string> refused = {
      "",
      "[]",
      "{}",
      R"({"readings":[]})",
      R"({"readings":[{"bssid":"a"}]})",
      R"({"readings":[{"rssiDbm":-60}]})",
      R"({"readings":[{"bssid":"","rssiDbm":-60}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60},{"bssid":"a","rssiDbm":-61}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":1}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-201}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-1e400}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-060}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60.}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60,"rssi_dbm":-60}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60,"extra":1}]})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"topK":1001})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"topK":-1})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"topK":2147483648})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"answer":7})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"answer":"TOP1"})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"site":"other"})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"topK":1,"top_k":1})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],"unknown":1})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}]}x)",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}],})",
      R"({"readings":[{"bssid":"a","rssiDbm":-60}])",
      "{\"readings\":[{\"bssid\":\"a\x01\",\"rssiDbm\":-60}]}",
      "{\"readings\":[{\"bssid\":\"" + std::string(65, 'a') + "\",\"rssiDbm\":-60}]}",
  };
  for (const std::string& body : refused) {
    LocalizeScan lean;
    EXPECT_FALSE(DecodeLocalizeScan(body, kSite, &lean)) << body;
    EXPECT_FALSE(GeneralScan(body).has_value()) << "the general path refuses " << body;
  }
}

// Every one-byte deletion, and every replacement by a byte of JSON's syntax, of a few bodies: the
// lean reader never accepts a body the general path refuses or reads otherwise.
TEST(LocalizeScanJsonTest, NoMutationMakesTheReadersDisagree) {
  const std::vector<std::string> seeds = {
      R"({"site":"campus","readings":[{"bssid":"WAP01","rssiDbm":-61.5e0},{"bssid":"WAP2","rssi_dbm":-7}],)"
      R"("topK":12,"answer":"ANSWER_MODE_TOP1","trackToken":"t","timestampMs":"12"})",
      R"({"readings":[{"bssid":"a","rssiDbm":-10},{"bssid":"b","rssiDbm":-0.5}],"top_k":1,"answer":1,"timestamp_ms":70})",
  };
  const std::string replacements = "{}[]:,\"\\ -+.0123456789eEantrul_x";
  size_t taken = 0;
  size_t tried = 0;
  LocalizeScan lean;  // reused, as the facade reuses its scan
  for (const std::string& seed : seeds) {
    std::vector<std::string> bodies;
    for (size_t i = 0; i < seed.size(); ++i) {
      bodies.push_back(seed.substr(0, i) + seed.substr(i + 1));
      for (char c : replacements) {
        std::string body = seed;
        body[i] = c;
        bodies.push_back(body);
      }
    }
    for (const std::string& body : bodies) {
      ++tried;
      if (!DecodeLocalizeScan(body, kSite, &lean)) continue;
      ++taken;
      std::optional<LocalizeScan> general = GeneralScan(body);
      ASSERT_TRUE(general.has_value()) << "the lean reader took a body the general path refuses: " << body;
      ExpectSameScan(lean, *general, body);
    }
  }
  // The mutations that keep a body in the common shape (a digit for a digit, and so on) are read.
  EXPECT_GT(taken, tried / 50) << taken << " of " << tried;
}

TEST(LocalizeScanJsonTest, AReusedScanHoldsOnlyTheLastBodysReadings) {
  LocalizeScan scan;
  ASSERT_TRUE(DecodeLocalizeScan(
      R"({"readings":[{"bssid":"a-long-bssid-beyond-small-strings","rssiDbm":-1},{"bssid":"b","rssiDbm":-2},)"
      R"({"bssid":"c","rssiDbm":-3}],"trackToken":"x","timestampMs":5,"topK":3})",
      kSite, &scan));
  ASSERT_TRUE(DecodeLocalizeScan(R"({"readings":[{"bssid":"d","rssiDbm":-4}]})", kSite, &scan));
  ASSERT_EQ(scan.readings.size(), 1u);
  EXPECT_EQ(scan.readings[0].bssid, "d");
  EXPECT_EQ(scan.readings[0].rssi_dbm, -4);
  EXPECT_EQ(scan.track_token, "");
  EXPECT_EQ(scan.timestamp_ms, 0);
  EXPECT_EQ(scan.options.top_k, 0);
}

// The lean reader knows LocalizeRequest's and Reading's fields by name: a field added to either
// must be added there too (until then every body with it goes the general way, but a default the
// lean path does not know of would be wrong).
TEST(LocalizeScanJsonTest, TheLeanReaderKnowsEveryFieldOfTheRequest) {
  auto names = [](const google::protobuf::Descriptor* d) {
    std::set<std::string> out;
    for (int i = 0; i < d->field_count(); ++i) out.insert(d->field(i)->name());
    return out;
  };
  EXPECT_EQ(names(v1::LocalizeRequest::descriptor()),
            (std::set<std::string>{"site", "readings", "top_k", "answer", "track_token", "timestamp_ms"}));
  EXPECT_EQ(names(v1::Reading::descriptor()), (std::set<std::string>{"bssid", "rssi_dbm"}));
}

}  // namespace
}  // namespace fabloc::server
