// Tests of LocalizerService's request ids (server/localizer_service.h): the form of a new id
// ("%08x-%06llx": the process's prefix, then a counter), one id per call, and which client-supplied
// ids are kept.
#include "server/localizer_service.h"

#include <cstdint>
#include <regex>
#include <string>

#include <gtest/gtest.h>

namespace fabloc::server {
namespace {

TEST(LocalizerServiceTest, NewRequestIdsShareTheProcessPrefixAndCountUp) {
  const std::regex form("[0-9a-f]{8}-[0-9a-f]{6,}");
  const std::string first = NewRequestId();
  ASSERT_TRUE(std::regex_match(first, form)) << first;
  uint64_t last = std::stoull(first.substr(9), nullptr, 16);
  for (int i = 0; i < 1000; ++i) {
    const std::string id = NewRequestId();
    ASSERT_TRUE(std::regex_match(id, form)) << id;
    EXPECT_EQ(id.substr(0, 8), first.substr(0, 8));
    const uint64_t count = std::stoull(id.substr(9), nullptr, 16);
    EXPECT_EQ(count, last + 1) << id;
    last = count;
  }
}

TEST(LocalizerServiceTest, AClientsRequestIdIsKeptOnlyWhenUsable) {
  EXPECT_EQ(RequestIdOrNew("abc.DEF_9-x"), "abc.DEF_9-x");
  EXPECT_EQ(RequestIdOrNew(std::string(64, 'a')), std::string(64, 'a'));
  const std::regex form("[0-9a-f]{8}-[0-9a-f]{6,}");
  for (const std::string& bad : {std::string(), std::string(65, 'a'), std::string("a b"),
                                std::string("x\ny"), std::string("caf\xc3\xa9")}) {
    const std::string id = RequestIdOrNew(bad);
    EXPECT_TRUE(std::regex_match(id, form)) << "'" << bad << "' gave " << id;
  }
}

}  // namespace
}  // namespace fabloc::server
