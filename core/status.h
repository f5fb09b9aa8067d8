// Status and StatusOr: how every fallible operation in fabloc reports failure.
//
// Errors travel as values, never as exceptions across module edges. A Status is a code plus a
// message that names what was wrong and with which input ("file x.csv line 12 column WAP007: ...")
// and, optionally, a reason: a stable upper-case name finer than the code that a client may branch
// on ("NO_KNOWN_ACCESS_POINT" and "SITE_NOT_FOUND" are both NOT_FOUND). The server translates code
// and reason once at each edge (gRPC status, HTTP status); server/error_reason.h lists the reasons.
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace fabloc {

enum class StatusCode {
  kOk = 0,
  kCancelled,
  kInvalidArgument,
  kDeadlineExceeded,
  kNotFound,
  kAlreadyExists,
  kPermissionDenied,
  kResourceExhausted,
  kFailedPrecondition,
  kAborted,
  kUnimplemented,
  kInternal,
  kUnavailable,
  kDataLoss,
  kUnauthenticated,
};

// Returns the canonical upper-case name of a code ("INVALID_ARGUMENT").
const char* StatusCodeName(StatusCode code);

// A cheap value: OK carries no allocation. Thread-compatible.
class Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }
  static Status InvalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
  static Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
  static Status AlreadyExists(std::string m) { return {StatusCode::kAlreadyExists, std::move(m)}; }
  static Status FailedPrecondition(std::string m) { return {StatusCode::kFailedPrecondition, std::move(m)}; }
  static Status ResourceExhausted(std::string m) { return {StatusCode::kResourceExhausted, std::move(m)}; }
  static Status Unavailable(std::string m) { return {StatusCode::kUnavailable, std::move(m)}; }
  static Status DeadlineExceeded(std::string m) { return {StatusCode::kDeadlineExceeded, std::move(m)}; }
  static Status Cancelled(std::string m) { return {StatusCode::kCancelled, std::move(m)}; }
  static Status DataLoss(std::string m) { return {StatusCode::kDataLoss, std::move(m)}; }
  static Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }
  static Status Unauthenticated(std::string m) { return {StatusCode::kUnauthenticated, std::move(m)}; }
  static Status PermissionDenied(std::string m) { return {StatusCode::kPermissionDenied, std::move(m)}; }
  static Status Unimplemented(std::string m) { return {StatusCode::kUnimplemented, std::move(m)}; }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "INVALID_ARGUMENT: message", or "OK".
  std::string ToString() const;

  // Returns a copy whose message is "prefix: message" (for adding context on the way up).
  Status WithContext(const std::string& prefix) const;

  // The reason given with WithReason, or empty.
  const std::string& reason() const { return reason_; }
  // Returns a copy carrying `reason` (an upper-case name such as "SITE_NOT_FOUND"). OK stays OK.
  Status WithReason(std::string reason) const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
  std::string reason_;
};

// Either a value or a non-OK Status. Accessing the value of an error is a programming error.
template <typename T>
class StatusOr {
 public:
  StatusOr(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT: implicit by design
    assert(!status_.ok() && "StatusOr built from an OK status has no value");
    if (status_.ok()) status_ = Status::Internal("StatusOr built from an OK status");
  }

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }

  const T& value() const& { assert(ok()); return *value_; }
  T& value() & { assert(ok()); return *value_; }
  T&& value() && { assert(ok()); return std::move(*value_); }
  const T& operator*() const& { return value(); }
  T& operator*() & { return value(); }
  const T* operator->() const { return &value(); }
  T* operator->() { return &value(); }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace fabloc

// Returns from the enclosing function when `expr` (a Status) is not OK.
#define FABLOC_RETURN_IF_ERROR(expr)            \
  do {                                          \
    ::fabloc::Status fabloc_status_ = (expr);   \
    if (!fabloc_status_.ok()) return fabloc_status_; \
  } while (0)
