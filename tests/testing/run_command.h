// RunCommand: runs a program (the `fabloc` CLI, python3, nginx -t) to completion, feeding it
// stdin and capturing stdout, stderr and the exit code, so tests can assert on exactly what a
// script calling it would see. Output goes through temporary files, so a chatty child can never
// block on a full pipe.
#pragma once

#include <fcntl.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "tests/testing/die_with_parent.h"

extern char** environ;

namespace fabloc::testing {

struct CommandResult {
  int exit_code = -1;  // the exit status, or 128 + signal when a signal ended it
  std::string out;
  std::string err;
};

inline std::ostream& operator<<(std::ostream& os, const CommandResult& r) {
  return os << "exit " << r.exit_code << "\n--- stdout\n" << r.out << "\n--- stderr\n" << r.err;
}

namespace run_command_internal {

inline std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace run_command_internal

// Runs argv[0] (a path, or a name looked up in $PATH) with `argv`, `stdin_text` on its standard
// input and `env` added to (or overriding) the environment. Waits for it to end.
inline CommandResult RunCommand(const std::vector<std::string>& argv,
                                const std::string& stdin_text = "",
                                const std::vector<std::pair<std::string, std::string>>& env = {}) {
  CommandResult result;
  char dir_template[] = "/tmp/fabloc-cmd-XXXXXX";
  if (mkdtemp(dir_template) == nullptr) {
    ADD_FAILURE() << "mkdtemp: " << std::strerror(errno);
    return result;
  }
  const std::string dir = dir_template;
  const std::string in_path = dir + "/stdin", out_path = dir + "/stdout", err_path = dir + "/stderr";
  std::ofstream(in_path, std::ios::binary) << stdin_text;

  // Everything the child needs is prepared before fork: it only calls async-signal-safe functions.
  std::vector<std::string> args = argv;
  std::vector<char*> arg_ptrs;
  for (std::string& a : args) arg_ptrs.push_back(a.data());
  arg_ptrs.push_back(nullptr);
  std::vector<std::string> env_entries;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry = *e;
    bool overridden = false;
    for (const auto& [key, value] : env) overridden |= entry.rfind(key + "=", 0) == 0;
    if (!overridden) env_entries.push_back(entry);
  }
  for (const auto& [key, value] : env) env_entries.push_back(key + "=" + value);
  std::vector<char*> env_ptrs;
  for (std::string& entry : env_entries) env_ptrs.push_back(entry.data());
  env_ptrs.push_back(nullptr);

  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    ADD_FAILURE() << "fork: " << std::strerror(errno);
    return result;
  }
  if (pid == 0) {
    if (!DieWithParent(parent)) _exit(126);
    const int in = open(in_path.c_str(), O_RDONLY);
    const int out = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    const int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (in < 0 || out < 0 || err < 0) _exit(126);
    dup2(in, 0);
    dup2(out, 1);
    dup2(err, 2);
    execvpe(arg_ptrs[0], arg_ptrs.data(), env_ptrs.data());
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.out = run_command_internal::Slurp(out_path);
  result.err = run_command_internal::Slurp(err_path);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  return result;
}

}  // namespace fabloc::testing
