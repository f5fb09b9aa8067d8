// The whole contents of a file, for tests that compare what a command or server wrote.
#pragma once

#include <fstream>
#include <sstream>
#include <string>

namespace fabloc::testing {

// The file's bytes; empty when it cannot be read (the caller's assertion then says what differs).
inline std::string FileContents(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream contents;
  contents << in.rdbuf();
  return contents.str();
}

}  // namespace fabloc::testing
