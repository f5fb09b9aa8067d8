// Env: the file system calls and the clock the model store depends on, behind one small interface
// (in the manner of LevelDB's Env), so tests can make any of them fail on purpose.
//
// Env::Default() is the real thing (POSIX calls, the system clock). tests/testing/fault_env.h
// wraps it and injects failures: a write that fails or runs out of space half-way, an fsync of the
// file or of its directory that fails, a link that fails. Every error is a Status naming the call
// and the path, with the system's reason ("write /m/site/.tmp-...: No space left on device").
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <string_view>

#include "core/status.h"

namespace fabloc::server {

// A file being written. Not thread-safe. Closes on destruction if Close was not called.
class WritableFile {
 public:
  virtual ~WritableFile() = default;
  // Writes all of `bytes` (retrying short writes). Errors name the file and errno's text.
  virtual Status Append(std::string_view bytes) = 0;
  virtual Status Sync() = 0;  // fsync
  virtual Status Close() = 0;
};

// Thread-safe.
class Env {
 public:
  virtual ~Env() = default;

  // The process-wide POSIX environment.
  static Env* Default();

  // Creates `path`, which must not exist yet (O_CREAT | O_EXCL), for writing.
  virtual StatusOr<std::unique_ptr<WritableFile>> NewWritableFile(const std::string& path) = 0;
  // mkdir; OK when the directory exists already.
  virtual Status CreateDir(const std::string& path) = 0;
  // fsync of a directory, so the names created in it survive a crash.
  virtual Status SyncDir(const std::string& path) = 0;
  // link(2): `to` becomes a second name of `from`. ALREADY_EXISTS when `to` exists (the atomic
  // claim of a version number).
  virtual Status Link(const std::string& from, const std::string& to) = 0;
  // unlink(2). NOT_FOUND when `path` does not exist.
  virtual Status Unlink(const std::string& path) = 0;

  // The wall clock (file ages are measured against it).
  virtual std::chrono::system_clock::time_point Now() = 0;
};

}  // namespace fabloc::server
