// FaultEnv: an Env (server/env.h) over the real file system that fails the calls a test names:
// the next create, write (an I/O error, or running out of space half-way through the bytes),
// fsync, close, link or directory fsync. Everything else passes through, so files really are
// written, linked and removed, and a test can look at the directory afterwards.
#pragma once

#include <cerrno>
#include <cstring>
#include <mutex>
#include <set>

#include "server/env.h"

namespace fabloc::testing {

enum class Fault { kCreate, kWrite, kNoSpace, kSync, kClose, kLink, kSyncDir };

// Thread-safe.
class FaultEnv final : public server::Env {
 public:
  // The next call of that kind fails (once).
  void FailNext(Fault fault) {
    std::lock_guard<std::mutex> lock(mu_);
    armed_.insert(fault);
  }
  // Shifts Now() (file ages) by `offset`.
  void AdvanceClock(std::chrono::seconds offset) {
    std::lock_guard<std::mutex> lock(mu_);
    offset_ += offset;
  }

  StatusOr<std::unique_ptr<server::WritableFile>> NewWritableFile(const std::string& path) override {
    if (Take(Fault::kCreate)) return Failure("create", path, EIO);
    StatusOr<std::unique_ptr<server::WritableFile>> file = real_->NewWritableFile(path);
    if (!file.ok()) return file.status();
    return std::unique_ptr<server::WritableFile>(new File(this, path, std::move(*file)));
  }
  Status CreateDir(const std::string& path) override { return real_->CreateDir(path); }
  Status SyncDir(const std::string& path) override {
    return Take(Fault::kSyncDir) ? Failure("fsync directory", path, EIO) : real_->SyncDir(path);
  }
  Status Link(const std::string& from, const std::string& to) override {
    return Take(Fault::kLink) ? Failure("link " + from + " ->", to, EIO) : real_->Link(from, to);
  }
  Status Unlink(const std::string& path) override { return real_->Unlink(path); }
  std::chrono::system_clock::time_point Now() override {
    std::lock_guard<std::mutex> lock(mu_);
    return real_->Now() + offset_;
  }

 private:
  class File final : public server::WritableFile {
   public:
    File(FaultEnv* env, std::string path, std::unique_ptr<server::WritableFile> real)
        : env_(env), path_(std::move(path)), real_(std::move(real)) {}
    Status Append(std::string_view bytes) override {
      if (env_->Take(Fault::kWrite)) return Failure("write", path_, EIO);
      if (env_->Take(Fault::kNoSpace)) {
        // Half the bytes reach the disk, then the device is full: a half-written file remains.
        FABLOC_RETURN_IF_ERROR(real_->Append(bytes.substr(0, bytes.size() / 2)));
        return Failure("write", path_, ENOSPC);
      }
      return real_->Append(bytes);
    }
    Status Sync() override {
      return env_->Take(Fault::kSync) ? Failure("fsync", path_, EIO) : real_->Sync();
    }
    Status Close() override {
      Status closed = real_->Close();
      return env_->Take(Fault::kClose) ? Failure("close", path_, EIO) : closed;
    }

   private:
    FaultEnv* const env_;
    const std::string path_;
    std::unique_ptr<server::WritableFile> real_;
  };

  static Status Failure(const std::string& call, const std::string& path, int err) {
    const std::string text = call + " " + path + ": " + std::strerror(err) + " (injected)";
    return err == ENOSPC ? Status::ResourceExhausted(text) : Status::Internal(text);
  }
  bool Take(Fault fault) {
    std::lock_guard<std::mutex> lock(mu_);
    return armed_.erase(fault) > 0;
  }

  server::Env* const real_ = server::Env::Default();
  std::mutex mu_;
  std::set<Fault> armed_;
  std::chrono::seconds offset_{0};
};

}  // namespace fabloc::testing
