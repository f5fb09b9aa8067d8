// docs/openapi.yaml against the HTTP facade: the document lists exactly the routes the facade
// registers (HttpFacadeRoutes(), the list it registers its handlers from), and the real server
// answers every documented route with something other than its "no route" refusal.
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "server/error_reason.h"
#include "server/http_facade.h"
#include "tests/testing/http_call.h"
#include "tests/testing/server_process.h"

namespace fabloc::server {
namespace {

// "METHOD /path" for every operation under `paths:` in the OpenAPI document. The document keeps
// one layout (two-space indents): a path key at indent 2, its operations at indent 4.
std::set<std::string> DocumentedRoutes(const std::string& file) {
  std::ifstream in(file);
  EXPECT_TRUE(in) << "cannot open " << file;
  std::set<std::string> routes;
  std::string line, path;
  bool in_paths = false;
  const std::set<std::string> methods = {"get", "put", "post", "delete", "patch", "head", "options"};
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line[0] != ' ') {
      in_paths = line == "paths:";
      continue;
    }
    if (!in_paths) continue;
    const size_t indent = line.find_first_not_of(' ');
    const size_t colon = line.find(':', indent);
    if (indent == 2 && line[2] == '/') {
      path = line.substr(2, line.rfind(':') - 2);
    } else if (indent == 4 && colon != std::string::npos &&
               methods.count(line.substr(4, colon - 4)) > 0) {
      std::string method = line.substr(4, colon - 4);
      for (char& c : method) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      routes.insert(method + " " + path);
    }
  }
  return routes;
}

const std::string kDocument = std::string(FABLOC_SOURCE_DIR) + "/docs/openapi.yaml";

TEST(OpenApiTest, DocumentListsExactlyTheServedRoutes) {
  std::set<std::string> served;
  for (const HttpRoute& route : HttpFacadeRoutes()) {
    served.insert(std::string(route.method) + " " + route.path);
  }
  ASSERT_FALSE(served.empty());
  const std::set<std::string> documented = DocumentedRoutes(kDocument);
  for (const std::string& route : served) {
    EXPECT_EQ(documented.count(route), 1u) << route << " is served but not in " << kDocument;
  }
  for (const std::string& route : documented) {
    EXPECT_EQ(served.count(route), 1u) << route << " is in " << kDocument << " but not served";
  }
}

// Every error reason the server can send is documented in the Error schema's enum and described.
TEST(OpenApiTest, DocumentListsEveryErrorReason) {
  std::ifstream in(kDocument);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t schema = text.find("    Error:\n");
  ASSERT_NE(schema, std::string::npos);
  const size_t enum_at = text.find("enum: [", schema);
  ASSERT_NE(enum_at, std::string::npos);
  const std::string listed = text.substr(enum_at, text.find(']', enum_at) - enum_at);
  for (const std::string reason : ErrorReasons()) {
    EXPECT_NE(listed.find(reason), std::string::npos) << reason << " is not in the Error enum";
    EXPECT_NE(text.find(reason + ":", schema), std::string::npos) << reason << " is not described";
  }
  // Errors without a finer cause carry their code's name.
  for (int code = 1; code <= static_cast<int>(StatusCode::kUnauthenticated); ++code) {
    const std::string name = StatusCodeName(static_cast<StatusCode>(code));
    EXPECT_NE(listed.find(name), std::string::npos) << name << " is not in the Error enum";
  }
}

// A server's answer to a route it does not have: 404 and "no route for ...".
bool IsNoRoute(const testing::HttpAnswer& answer) {
  return answer.status == 404 && answer.error_message.rfind("no route for", 0) == 0;
}

TEST(OpenApiTest, RealServerAnswersEveryDocumentedRoute) {
  std::unique_ptr<testing::ServerProcess> server = testing::ServerProcess::Start({});
  ASSERT_NE(server, nullptr);

  // The probe tells the two apart: an undocumented path gets the no-route refusal.
  const testing::HttpAnswer unknown = testing::HttpCall(server->http_base(), "GET", "/v1/nothing");
  EXPECT_TRUE(IsNoRoute(unknown)) << unknown;

  const std::set<std::string> documented = DocumentedRoutes(kDocument);
  ASSERT_GE(documented.size(), 8u);
  for (const std::string& route : documented) {
    const std::string method = route.substr(0, route.find(' '));
    std::string path = route.substr(route.find(' ') + 1);
    if (size_t at = path.find("{site}"); at != std::string::npos) path.replace(at, 6, "no-such-site");
    const testing::HttpAnswer answer = testing::HttpCall(server->http_base(), method, path, "{}");
    ASSERT_NE(answer.status, 0) << route << ": " << answer;
    EXPECT_FALSE(IsNoRoute(answer)) << route << ": " << answer;
    if (answer.status == 404) {
      // A documented route may say the site is unknown, in the documented error body.
      EXPECT_TRUE(answer.error_body) << route << ": " << answer;
      EXPECT_EQ(answer.error_code, "NOT_FOUND") << route << ": " << answer;
      EXPECT_NE(answer.error_message.find("no-such-site"), std::string::npos) << route;
    }
  }
}

}  // namespace
}  // namespace fabloc::server
