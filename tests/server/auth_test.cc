// Tests of Authenticator against real key files in a temporary directory.
#include "server/auth.h"

#include <stdlib.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/testing/api_keys.h"

namespace fabloc::server {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

using ::fabloc::testing::KeyJson;
using ::fabloc::testing::Sha256Hex;

class AuthenticatorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/fabloc-auth-test-XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
    path_ = dir_ + "/keys.json";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  void Write(const std::string& text) { testing::WriteFileAtomically(path_, text); }
  void WriteKeys(const std::vector<std::string>& keys) { testing::WriteKeyFile(path_, keys); }
  std::unique_ptr<Authenticator> Load() {
    auto auth = Authenticator::FromFile(path_);
    EXPECT_TRUE(auth.ok()) << auth.status().ToString();
    return auth.ok() ? std::move(auth).value() : nullptr;
  }
  Status LoadError(const std::string& text) {
    Write(text);
    auto auth = Authenticator::FromFile(path_);
    EXPECT_FALSE(auth.ok()) << "accepted: " << text;
    return auth.ok() ? Status::Ok() : auth.status();
  }

  std::string dir_;
  std::string path_;
};

TEST_F(AuthenticatorTest, AcceptsValidKeyAndReturnsItsName) {
  WriteKeys({KeyJson("lobby-app", "s3cret-token", "localize", R"(["campus-a"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  EXPECT_TRUE(auth->enabled());
  EXPECT_EQ(auth->key_count(), 1u);
  auto name = auth->Authenticate("Bearer s3cret-token", Scope::kLocalize, "campus-a");
  ASSERT_TRUE(name.ok()) << name.status().ToString();
  EXPECT_EQ(*name, "lobby-app");
  EXPECT_TRUE(auth->Authorize("bearer s3cret-token", Scope::kLocalize, "campus-a").ok());
  EXPECT_TRUE(auth->Authorize("  BEARER   s3cret-token  ", Scope::kLocalize, "campus-a").ok());
}

TEST_F(AuthenticatorTest, HashesTokenWithSha256) {
  // SHA-256("abc") from FIPS 180-2, written out so the test does not trust the code under test.
  Write(R"({"keys": [{"name": "k", "scope": "localize", "sites": ["*"],
            "sha256": "BA7816BF8F01CFEA414140DE5DAE2223B00361A396177A9CB410FF61F20015AD"}]})");
  auto auth = Load();
  ASSERT_TRUE(auth);
  EXPECT_TRUE(auth->Authorize("Bearer abc", Scope::kLocalize, "x").ok());
  EXPECT_EQ(auth->Authorize("Bearer abd", Scope::kLocalize, "x").code(), StatusCode::kUnauthenticated);
}

TEST_F(AuthenticatorTest, MissingOrMalformedHeaderIsUnauthenticated) {
  WriteKeys({KeyJson("k", "tok", "admin", R"(["*"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  for (const char* header : {"", "Bearer", "Bearer ", "Basic dG9rOg==", "Bearertok", "tok",
                             "Bearer tok extra", "Bearer t\x01k"}) {
    Status s = auth->Authorize(header, Scope::kLocalize, "a");
    EXPECT_EQ(s.code(), StatusCode::kUnauthenticated) << "header: " << header;
    EXPECT_THAT(s.message(), HasSubstr("missing bearer token")) << "header: " << header;
  }
}

TEST_F(AuthenticatorTest, WrongTokenIsUnknownKeyAndNeverEchoed) {
  WriteKeys({KeyJson("k", "right-token", "admin", R"(["*"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  Status s = auth->Authorize("Bearer wrong-token-value", Scope::kLocalize, "a");
  EXPECT_EQ(s.code(), StatusCode::kUnauthenticated);
  EXPECT_THAT(s.message(), HasSubstr("unknown API key"));
  EXPECT_THAT(s.message(), Not(HasSubstr("wrong-token-value")));
}

TEST_F(AuthenticatorTest, LocalizeKeyCannotAdminister) {
  WriteKeys({KeyJson("phone-app", "phone-token", "localize", R"(["*"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  EXPECT_TRUE(auth->Authorize("Bearer phone-token", Scope::kLocalize, "campus-a").ok());
  Status s = auth->Authorize("Bearer phone-token", Scope::kAdmin, "campus-a");
  EXPECT_EQ(s.code(), StatusCode::kPermissionDenied);
  EXPECT_THAT(s.message(), HasSubstr("phone-app"));
  EXPECT_THAT(s.message(), HasSubstr("campus-a"));
  EXPECT_THAT(s.message(), HasSubstr("admin"));
  EXPECT_THAT(s.message(), Not(HasSubstr("phone-token")));
}

TEST_F(AuthenticatorTest, AdminMayLocalize) {
  WriteKeys({KeyJson("ops", "ops-token", "admin", R"(["campus-a"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  EXPECT_TRUE(auth->Authorize("Bearer ops-token", Scope::kAdmin, "campus-a").ok());
  EXPECT_TRUE(auth->Authorize("Bearer ops-token", Scope::kLocalize, "campus-a").ok());
}

TEST_F(AuthenticatorTest, SiteGrantsAreEnforcedAndWildcardGrantsAll) {
  WriteKeys({KeyJson("a-only", "tok-a", "admin", R"(["campus-a", "campus-c"])"),
             KeyJson("everywhere", "tok-all", "localize", R"(["*"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  EXPECT_TRUE(auth->Authorize("Bearer tok-a", Scope::kAdmin, "campus-c").ok());
  Status s = auth->Authorize("Bearer tok-a", Scope::kLocalize, "campus-b");
  EXPECT_EQ(s.code(), StatusCode::kPermissionDenied);
  EXPECT_THAT(s.message(), HasSubstr("a-only"));
  EXPECT_THAT(s.message(), HasSubstr("campus-b"));
  // A prefix of a granted site is another site.
  EXPECT_EQ(auth->Authorize("Bearer tok-a", Scope::kLocalize, "campus").code(),
            StatusCode::kPermissionDenied);
  for (const char* site : {"campus-a", "campus-b", "anything"}) {
    EXPECT_TRUE(auth->Authorize("Bearer tok-all", Scope::kLocalize, site).ok()) << site;
  }
  EXPECT_EQ(auth->Authorize("Bearer tok-all", Scope::kAdmin, "campus-a").code(),
            StatusCode::kPermissionDenied);
}

TEST_F(AuthenticatorTest, SitelessOperationNeedsOnlyAValidKey) {
  WriteKeys({KeyJson("a-only", "tok-a", "localize", R"(["campus-a"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  EXPECT_TRUE(auth->Authorize("Bearer tok-a", Scope::kLocalize, "").ok());
  EXPECT_EQ(auth->Authorize("Bearer nope", Scope::kLocalize, "").code(), StatusCode::kUnauthenticated);
  EXPECT_EQ(auth->Authorize("", Scope::kLocalize, "").code(), StatusCode::kUnauthenticated);
}

TEST_F(AuthenticatorTest, DisabledAllowsEverything) {
  auto auth = Authenticator::Disabled();
  EXPECT_FALSE(auth->enabled());
  EXPECT_TRUE(auth->Authorize("", Scope::kAdmin, "any").ok());
  EXPECT_TRUE(auth->Authorize("Bearer junk", Scope::kAdmin, "").ok());
  EXPECT_EQ(*auth->Authenticate("", Scope::kLocalize, "x"), "anonymous");
  EXPECT_TRUE(auth->Reload().ok());
}

TEST_F(AuthenticatorTest, ReloadPicksUpNewKeysAndRevokesRemovedOnes) {
  WriteKeys({KeyJson("old", "old-token", "localize", R"(["*"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  WriteKeys({KeyJson("new", "new-token", "localize", R"(["*"])")});
  EXPECT_TRUE(auth->Authorize("Bearer old-token", Scope::kLocalize, "s").ok()) << "before Reload";
  ASSERT_TRUE(auth->Reload().ok());
  EXPECT_TRUE(auth->Authorize("Bearer new-token", Scope::kLocalize, "s").ok());
  EXPECT_EQ(auth->Authorize("Bearer old-token", Scope::kLocalize, "s").code(),
            StatusCode::kUnauthenticated);
}

TEST_F(AuthenticatorTest, ReloadOfMalformedFileKeepsOldKeys) {
  WriteKeys({KeyJson("old", "old-token", "localize", R"(["*"])")});
  auto auth = Load();
  ASSERT_TRUE(auth);
  Write(R"({"keys": [{"name": "half-written", )");
  Status s = auth->Reload();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr(path_));
  EXPECT_TRUE(auth->Authorize("Bearer old-token", Scope::kLocalize, "s").ok());
  EXPECT_EQ(auth->key_count(), 1u);

  std::filesystem::remove(path_);
  EXPECT_FALSE(auth->Reload().ok());
  EXPECT_TRUE(auth->Authorize("Bearer old-token", Scope::kLocalize, "s").ok());
}

TEST_F(AuthenticatorTest, MalformedFilesAreRefusedNamingFileAndField) {
  const std::string good = Sha256Hex("t");
  struct Case {
    std::string text;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"not json", "not valid JSON"},
      {"[]", "expected a JSON object"},
      {R"({"kees": []})", "unknown top-level field 'kees'"},
      {R"({})", "\"keys\" is missing"},
      {R"({"keys": {}})", "not an array"},
      {R"({"keys": [7]})", "keys[0]: expected an object"},
      {R"({"keys": [{"sha256": ")" + good + R"(", "scope": "admin", "sites": ["*"]}]})", "keys[0].name"},
      {R"({"keys": [{"name": "", "sha256": ")" + good + R"(", "scope": "admin", "sites": ["*"]}]})",
       "keys[0].name"},
      {R"({"keys": [{"name": "a", "sha256": ")" + good + R"(", "scope": "admin", "sites": ["*"]},
                    {"name": "b", "sha256": "abc123", "scope": "admin", "sites": ["*"]}]})",
       "keys[1].sha256: expected 64 hex digits"},
      {R"({"keys": [{"name": "a", "sha256": ")" + std::string(64, 'g') +
           R"(", "scope": "admin", "sites": ["*"]}]})",
       "keys[0].sha256"},
      {R"({"keys": [{"name": "a", "sha256": ")" + good + R"(", "scope": "root", "sites": ["*"]}]})",
       "keys[0].scope: expected \"localize\" or \"admin\", got 'root'"},
      {R"({"keys": [{"name": "a", "sha256": ")" + good + R"(", "scope": "admin", "sites": []}]})",
       "keys[0].sites"},
      {R"({"keys": [{"name": "a", "sha256": ")" + good + R"(", "scope": "admin", "sites": "*"}]})",
       "keys[0].sites"},
      {R"({"keys": [{"name": "a", "sha256": ")" + good + R"(", "scope": "admin", "sites": ["x", 3]}]})",
       "keys[0].sites[1]"},
      {R"({"keys": [{"name": "a", "sha256": ")" + good + R"(", "scope": "admin", "site": ["*"]}]})",
       "keys[0]: unknown field 'site'"},
      {R"({"keys": [{"name": "a", "sha256": ")" + good + R"(", "scope": "admin", "sites": ["*"]},
                    {"name": "a", "sha256": ")" + Sha256Hex("u") + R"(", "scope": "admin", "sites": ["*"]}]})",
       "keys[1].name: duplicate of keys[0].name"},
      {R"({"keys": [{"name": "a", "sha256": ")" + good + R"(", "scope": "admin", "sites": ["*"]},
                    {"name": "b", "sha256": ")" + good + R"(", "scope": "admin", "sites": ["*"]}]})",
       "keys[1].sha256: duplicate"},
  };
  for (const Case& c : cases) {
    Status s = LoadError(c.text);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.text;
    EXPECT_THAT(s.message(), HasSubstr("api key file " + path_)) << c.text;
    EXPECT_THAT(s.message(), HasSubstr(c.expected)) << c.text;
  }
}

TEST_F(AuthenticatorTest, MissingFileIsNamed) {
  auto auth = Authenticator::FromFile(dir_ + "/no-such-keys.json");
  ASSERT_FALSE(auth.ok());
  EXPECT_THAT(auth.status().message(), HasSubstr(dir_ + "/no-such-keys.json"));
  EXPECT_THAT(auth.status().message(), HasSubstr("cannot open"));
}

TEST_F(AuthenticatorTest, EmptyKeyListDeniesEveryone) {
  Write(R"({"keys": []})");
  auto auth = Load();
  ASSERT_TRUE(auth);
  EXPECT_EQ(auth->key_count(), 0u);
  EXPECT_EQ(auth->Authorize("Bearer x", Scope::kLocalize, "").code(), StatusCode::kUnauthenticated);
}

TEST_F(AuthenticatorTest, ReloadWhileAuthorizingIsSafe) {
  const std::string both = KeyJson("steady", "steady-token", "localize", R"(["*"])");
  WriteKeys({both});
  auto auth = Load();
  ASSERT_TRUE(auth);
  std::atomic<bool> stop{false};
  std::atomic<int> failures{0};
  std::vector<std::thread> readers;
  for (int t = 0; t < 4; ++t) {
    readers.emplace_back([&] {
      while (!stop.load()) {
        if (!auth->Authorize("Bearer steady-token", Scope::kLocalize, "s").ok()) failures.fetch_add(1);
      }
    });
  }
  for (int i = 0; i < 200; ++i) {
    if (i % 2) {
      WriteKeys({both, KeyJson("extra", "extra-" + std::to_string(i), "admin", R"(["*"])")});
    } else {
      WriteKeys({both});
    }
    ASSERT_TRUE(auth->Reload().ok());
  }
  stop.store(true);
  for (auto& t : readers) t.join();
  EXPECT_EQ(failures.load(), 0);
}

}  // namespace
}  // namespace fabloc::server
