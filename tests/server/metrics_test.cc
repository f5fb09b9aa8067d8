// Tests of Metrics: requests recorded by labels given as views of any storage land in one series
// per label set, and the exposition counts and orders them.
#include "server/metrics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

namespace fabloc::server {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

TEST(MetricsTest, OneSeriesPerLabelSetWhateverHoldsTheLabels) {
  Metrics metrics;
  std::string site = "campus";
  metrics.Record("http", "Localize", site, StatusCode::kOk, 0.0002);
  site = "campus";  // same labels, other storage: the lookup must compare the text
  metrics.Record(std::string("http"), std::string("Localize"), site, StatusCode::kOk, 0.002);
  metrics.Record("http", "Localize", "campus", StatusCode::kInvalidArgument, 0.0001);
  metrics.Record("grpc", "Localize", "campus", StatusCode::kOk, 0.0003);

  const std::string text = metrics.Render({}, {});
  EXPECT_THAT(text, HasSubstr(R"(fabloc_requests_total{protocol="http",method="Localize",site="campus",code="OK"} 2)"));
  EXPECT_THAT(text, HasSubstr(
      R"(fabloc_requests_total{protocol="http",method="Localize",site="campus",code="INVALID_ARGUMENT"} 1)"));
  EXPECT_THAT(text, HasSubstr(R"(fabloc_requests_total{protocol="grpc",method="Localize",site="campus",code="OK"} 1)"));
  EXPECT_THAT(text, Not(HasSubstr(R"(code="OK"} 3)")));
  // Both codes of the http series share one histogram; the 2 ms request is above the 1 ms bucket.
  EXPECT_THAT(text, HasSubstr(
      R"(fabloc_request_duration_seconds_count{protocol="http",method="Localize",site="campus"} 3)"));
  EXPECT_THAT(text, HasSubstr(
      R"(fabloc_request_duration_seconds_bucket{protocol="http",method="Localize",site="campus",le="0.001"} 2)"));
  EXPECT_THAT(text, HasSubstr(
      R"(fabloc_request_duration_seconds_count{protocol="grpc",method="Localize",site="campus"} 1)"));
  // Series are printed in label order: grpc before http.
  EXPECT_LT(text.find(R"(fabloc_requests_total{protocol="grpc")"),
            text.find(R"(fabloc_requests_total{protocol="http")"));
}

}  // namespace
}  // namespace fabloc::server
