// The dashboard compiled into fabloc-server: every embedded asset has its route in the facade's
// table, the real server serves each byte for byte with its type and a Content-Security-Policy
// that keeps the page on this server, and the page refers to no asset that is not embedded.
#include <gtest/gtest.h>

#include <regex>
#include <set>
#include <string>

#include "server/dashboard_assets.h"
#include "server/http_facade.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_process.h"

namespace fabloc::server {
namespace {

TEST(DashboardAssetsTest, EveryAssetIsRoutedAndEveryReferenceEmbedded) {
  std::set<std::string> routed;
  for (const HttpRoute& route : HttpFacadeRoutes()) {
    if (std::string(route.method) == "GET") routed.insert(std::string(route.path));
  }
  ASSERT_FALSE(DashboardAssets().empty());
  for (const DashboardAsset& asset : DashboardAssets()) {
    EXPECT_EQ(routed.count(std::string(asset.path)), 1u) << asset.path << " is embedded but not routed";
    EXPECT_FALSE(asset.body.empty()) << asset.path;
  }
  const DashboardAsset* index = FindDashboardAsset("/");
  ASSERT_NE(index, nullptr);
  EXPECT_EQ(index->content_type.rfind("text/html", 0), 0u);
  const std::string html(index->body);
  const std::regex reference(R"re(\b(?:src|href)\s*=\s*"([^"]*)")re");
  int references = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), reference); it != std::sregex_iterator(); ++it) {
    const std::string target = (*it)[1];
    ++references;
    if (target.rfind("data:", 0) == 0) continue;
    EXPECT_NE(FindDashboardAsset(target), nullptr) << "the page refers to " << target << ", which is not embedded";
  }
  EXPECT_GE(references, 2);
  EXPECT_EQ(FindDashboardAsset("/dashboard/missing.js"), nullptr);
}

TEST(DashboardAssetsTest, RealServerServesEachAssetWithItsPolicy) {
  auto server = testing::ServerProcess::Start({});
  ASSERT_NE(server, nullptr);
  for (const DashboardAsset& asset : DashboardAssets()) {
    const testing::HttpAnswer a = testing::HttpCall(server->http_base(), "GET", std::string(asset.path));
    ASSERT_EQ(a.status, 200) << asset.path << ": " << a;
    EXPECT_EQ(a.body, asset.body) << asset.path;
    auto header = [&](const char* name) {
      auto it = a.headers.find(name);
      return it == a.headers.end() ? std::string() : it->second;
    };
    EXPECT_EQ(header("Content-Type"), asset.content_type) << asset.path;
    const std::string csp = header("Content-Security-Policy");
    EXPECT_NE(csp.find("default-src 'none'"), std::string::npos) << asset.path << ": " << csp;
    EXPECT_NE(csp.find("connect-src 'self'"), std::string::npos) << asset.path << ": " << csp;
    EXPECT_EQ(header("X-Content-Type-Options"), "nosniff");
  }
  // A path that only looks like an asset is the JSON 404, not the page.
  const testing::HttpAnswer missing = testing::HttpCall(server->http_base(), "GET", "/dashboard/app.jsx");
  EXPECT_EQ(missing.status, 404) << missing;
}

}  // namespace
}  // namespace fabloc::server
