// Mapping gRPC statuses and HTTP error responses back to fabloc::Status.
#include "client/remote_status.h"

#include <string>

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/wire_format_lite.h>
#include <nlohmann/json.hpp>

namespace fabloc::client {

namespace {

constexpr StatusCode kAllCodes[] = {
    StatusCode::kOk,           StatusCode::kCancelled,         StatusCode::kInvalidArgument,
    StatusCode::kDeadlineExceeded, StatusCode::kNotFound,      StatusCode::kAlreadyExists,
    StatusCode::kPermissionDenied, StatusCode::kResourceExhausted, StatusCode::kFailedPrecondition,
    StatusCode::kAborted,      StatusCode::kUnimplemented,     StatusCode::kInternal,
    StatusCode::kUnavailable,  StatusCode::kDataLoss,          StatusCode::kUnauthenticated,
};

StatusCode FromGrpcCode(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return StatusCode::kOk;
    case grpc::StatusCode::CANCELLED: return StatusCode::kCancelled;
    case grpc::StatusCode::INVALID_ARGUMENT: return StatusCode::kInvalidArgument;
    case grpc::StatusCode::DEADLINE_EXCEEDED: return StatusCode::kDeadlineExceeded;
    case grpc::StatusCode::NOT_FOUND: return StatusCode::kNotFound;
    case grpc::StatusCode::ALREADY_EXISTS: return StatusCode::kAlreadyExists;
    case grpc::StatusCode::PERMISSION_DENIED: return StatusCode::kPermissionDenied;
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return StatusCode::kResourceExhausted;
    case grpc::StatusCode::FAILED_PRECONDITION: return StatusCode::kFailedPrecondition;
    case grpc::StatusCode::ABORTED: return StatusCode::kAborted;
    case grpc::StatusCode::OUT_OF_RANGE: return StatusCode::kInvalidArgument;
    case grpc::StatusCode::UNIMPLEMENTED: return StatusCode::kUnimplemented;
    case grpc::StatusCode::UNAVAILABLE: return StatusCode::kUnavailable;
    case grpc::StatusCode::DATA_LOSS: return StatusCode::kDataLoss;
    case grpc::StatusCode::UNAUTHENTICATED: return StatusCode::kUnauthenticated;
    default: return StatusCode::kInternal;
  }
}

std::string FirstLine(std::string_view text) {
  std::string_view line = text.substr(0, text.find('\n'));
  if (line.size() > 200) line = line.substr(0, 200);
  return std::string(line);
}

}  // namespace

std::optional<StatusCode> StatusCodeFromName(std::string_view name) {
  for (StatusCode code : kAllCodes) {
    if (name == StatusCodeName(code)) return code;
  }
  return std::nullopt;
}

StatusCode StatusCodeFromHttp(int http_status) {
  switch (http_status) {
    case 400: return StatusCode::kInvalidArgument;
    case 401: return StatusCode::kUnauthenticated;
    case 403: return StatusCode::kPermissionDenied;
    case 404: return StatusCode::kNotFound;
    case 405: return StatusCode::kUnimplemented;
    case 409: return StatusCode::kAlreadyExists;
    case 412: return StatusCode::kFailedPrecondition;
    case 413: return StatusCode::kInvalidArgument;
    case 429: return StatusCode::kResourceExhausted;
    case 499: return StatusCode::kCancelled;
    case 501: return StatusCode::kUnimplemented;
    case 502:
    case 503: return StatusCode::kUnavailable;
    case 504: return StatusCode::kDeadlineExceeded;
    default: return http_status >= 500 ? StatusCode::kInternal : StatusCode::kInvalidArgument;
  }
}

namespace {

// The length-delimited field `field` of the protobuf message `bytes` (the first such), or nullopt.
std::optional<std::string> LengthDelimitedField(std::string_view bytes, uint32_t field) {
  google::protobuf::io::CodedInputStream in(reinterpret_cast<const uint8_t*>(bytes.data()),
                                            static_cast<int>(bytes.size()));
  while (uint32_t tag = in.ReadTag()) {
    const uint32_t wire_type = tag & 7;
    if ((tag >> 3) == field && wire_type == 2) {
      uint32_t length = 0;
      std::string value;
      if (!in.ReadVarint32(&length) || !in.ReadString(&value, static_cast<int>(length))) break;
      return value;
    }
    if (!google::protobuf::internal::WireFormatLite::SkipField(&in, tag)) break;
  }
  return std::nullopt;
}

}  // namespace

std::string ReasonFromGrpcDetails(std::string_view details) {
  // google.rpc.Status.details (3) -> Any.value (2) -> ErrorInfo.reason (1).
  std::optional<std::string> any = LengthDelimitedField(details, 3);
  if (!any) return "";
  std::optional<std::string> info = LengthDelimitedField(*any, 2);
  if (!info) return "";
  return LengthDelimitedField(*info, 1).value_or("");
}

Status FromGrpcStatus(const grpc::Status& status, std::string_view address) {
  StatusCode code = FromGrpcCode(status.error_code());
  if (code == StatusCode::kOk) return Status::Ok();
  std::string message = status.error_message();
  if (code == StatusCode::kUnavailable || code == StatusCode::kDeadlineExceeded) {
    message = "gRPC server " + std::string(address) + ": " + message;
  }
  const std::string reason = ReasonFromGrpcDetails(status.error_details());
  Status out(code, std::move(message));
  return reason.empty() ? out : out.WithReason(reason);
}

Status FromHttpError(int http_status, std::string_view body) {
  StatusCode code = StatusCodeFromHttp(http_status);
  std::string message = "HTTP " + std::to_string(http_status);
  std::string reason;
  nlohmann::json parsed = nlohmann::json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (parsed.is_object() && parsed.contains("error") && parsed["error"].is_object()) {
    const nlohmann::json& error = parsed["error"];
    if (error.contains("code") && error["code"].is_string()) {
      if (auto named = StatusCodeFromName(error["code"].get<std::string>())) code = *named;
    }
    if (error.contains("message") && error["message"].is_string()) {
      message = error["message"].get<std::string>();
    }
    if (error.contains("reason") && error["reason"].is_string()) {
      reason = error["reason"].get<std::string>();
    }
  } else if (!body.empty()) {
    message += ": " + FirstLine(body);
  }
  if (code == StatusCode::kOk) code = StatusCode::kInternal;
  Status out(code, std::move(message));
  return reason.empty() ? out : out.WithReason(reason);
}

}  // namespace fabloc::client
