// The test harness's ServerProcess (tests/testing/server_process.h): a fabloc-server it started
// dies with the test process, even when that process aborts and no destructor runs, so a crashed
// test never leaves a server holding ports and files for the tests after it.
#include "tests/testing/server_process.h"

#include <signal.h>
#include <sys/types.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace fabloc::testing {
namespace {

// The state letter of /proc/<pid>/stat ('R', 'S', 'Z', ...), or '\0' when no such process exists.
char ProcessState(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // "pid (comm) S ...": comm may hold spaces and parentheses, so read after the last ')'.
  const size_t close = stat.rfind(')');
  if (close == std::string::npos || close + 2 >= stat.size()) return '\0';
  return stat[close + 2];
}

TEST(ServerProcessTest, ServerDiesWhenTheTestProcessAborts) {
  ScopedTempDir dir;
  ASSERT_FALSE(dir.path().empty());
  const std::string pid_file = dir.path() + "/server.pid";
  // "fast": the death-test child is a fork of this process, so it sees `dir` as it is here.
  GTEST_FLAG_SET(death_test_style, "fast");
  EXPECT_DEATH(
      {
        auto server = ServerProcess::Start({.model_dir = dir.path() + "/models"});
        if (server != nullptr) std::ofstream(pid_file) << server->pid() << "\n";
        std::abort();  // no destructor stops the server
      },
      "");

  pid_t server_pid = 0;
  std::ifstream(pid_file) >> server_pid;
  ASSERT_GT(server_pid, 0) << "the aborting test did not start its server";
  // Gone, or a zombie waiting for whoever inherited it to reap it: either way no longer serving.
  const bool died = WaitFor(
      [&] {
        const char state = ProcessState(server_pid);
        return state == '\0' || state == 'Z' || state == 'X';
      },
      std::chrono::seconds(60));
  EXPECT_TRUE(died) << "fabloc-server " << server_pid << " outlived the test that started it (state "
                    << ProcessState(server_pid) << ")";
  if (!died) kill(server_pid, SIGKILL);
}

}  // namespace
}  // namespace fabloc::testing
