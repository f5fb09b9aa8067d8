// Env::Default(): POSIX file calls and the system clock.
#include "server/env.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace fabloc::server {
namespace {

Status Errno(const std::string& call, const std::string& path, int err) {
  const std::string text = call + " " + path + ": " + std::strerror(err);
  switch (err) {
    case ENOENT: return Status::NotFound(text);
    case EEXIST: return Status::AlreadyExists(text);
    case EACCES:
    case EPERM:
    case EROFS: return Status::PermissionDenied(text);
    case ENOSPC:
    case EDQUOT: return Status::ResourceExhausted(text);
    default: return Status::Internal(text);
  }
}

class PosixWritableFile final : public WritableFile {
 public:
  PosixWritableFile(std::string path, int fd) : path_(std::move(path)), fd_(fd) {}
  ~PosixWritableFile() override {
    if (fd_ >= 0) ::close(fd_);
  }

  Status Append(std::string_view bytes) override {
    size_t written = 0;
    while (written < bytes.size()) {
      const ssize_t n = ::write(fd_, bytes.data() + written, bytes.size() - written);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return Errno("write", path_, errno);
      if (n == 0) return Errno("write", path_, ENOSPC);
      written += static_cast<size_t>(n);
    }
    return Status::Ok();
  }
  Status Sync() override {
    return ::fsync(fd_) == 0 ? Status::Ok() : Errno("fsync", path_, errno);
  }
  Status Close() override {
    const int fd = fd_;
    fd_ = -1;
    return ::close(fd) == 0 ? Status::Ok() : Errno("close", path_, errno);
  }

 private:
  const std::string path_;
  int fd_;
};

class PosixEnv final : public Env {
 public:
  StatusOr<std::unique_ptr<WritableFile>> NewWritableFile(const std::string& path) override {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) return Errno("create", path, errno);
    return std::unique_ptr<WritableFile>(new PosixWritableFile(path, fd));
  }
  Status CreateDir(const std::string& path) override {
    if (::mkdir(path.c_str(), 0755) == 0 || errno == EEXIST) return Status::Ok();
    return Errno("mkdir", path, errno);
  }
  Status SyncDir(const std::string& path) override {
    const int fd = ::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) return Errno("open directory", path, errno);
    const int rc = ::fsync(fd);
    const int err = errno;
    ::close(fd);
    return rc == 0 ? Status::Ok() : Errno("fsync directory", path, err);
  }
  Status Link(const std::string& from, const std::string& to) override {
    return ::link(from.c_str(), to.c_str()) == 0 ? Status::Ok()
                                                 : Errno("link " + from + " ->", to, errno);
  }
  Status Unlink(const std::string& path) override {
    return ::unlink(path.c_str()) == 0 ? Status::Ok() : Errno("unlink", path, errno);
  }
  std::chrono::system_clock::time_point Now() override { return std::chrono::system_clock::now(); }
};

}  // namespace

Env* Env::Default() {
  static PosixEnv* env = new PosixEnv;
  return env;
}

}  // namespace fabloc::server
