// Translating fabloc::Status into grpc::Status.
#include "server/grpc_status.h"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

#include "server/error_reason.h"

namespace fabloc::server {

grpc::StatusCode ToGrpcCode(StatusCode code) {
  switch (code) {
    case StatusCode::kOk: return grpc::StatusCode::OK;
    case StatusCode::kCancelled: return grpc::StatusCode::CANCELLED;
    case StatusCode::kInvalidArgument: return grpc::StatusCode::INVALID_ARGUMENT;
    case StatusCode::kDeadlineExceeded: return grpc::StatusCode::DEADLINE_EXCEEDED;
    case StatusCode::kNotFound: return grpc::StatusCode::NOT_FOUND;
    case StatusCode::kAlreadyExists: return grpc::StatusCode::ALREADY_EXISTS;
    case StatusCode::kPermissionDenied: return grpc::StatusCode::PERMISSION_DENIED;
    case StatusCode::kResourceExhausted: return grpc::StatusCode::RESOURCE_EXHAUSTED;
    case StatusCode::kFailedPrecondition: return grpc::StatusCode::FAILED_PRECONDITION;
    case StatusCode::kAborted: return grpc::StatusCode::ABORTED;
    case StatusCode::kUnimplemented: return grpc::StatusCode::UNIMPLEMENTED;
    case StatusCode::kInternal: return grpc::StatusCode::INTERNAL;
    case StatusCode::kUnavailable: return grpc::StatusCode::UNAVAILABLE;
    case StatusCode::kDataLoss: return grpc::StatusCode::DATA_LOSS;
    case StatusCode::kUnauthenticated: return grpc::StatusCode::UNAUTHENTICATED;
  }
  return grpc::StatusCode::UNKNOWN;
}

namespace {

// Protobuf wire format by hand: google.rpc's protos are not installed here, and three small
// messages do not justify generating them.
void PutLengthDelimited(google::protobuf::io::CodedOutputStream* out, int field,
                        const std::string& bytes) {
  out->WriteTag(static_cast<uint32_t>(field << 3 | 2));
  out->WriteVarint32(static_cast<uint32_t>(bytes.size()));
  out->WriteString(bytes);
}

template <typename Fill>
std::string Encode(Fill fill) {
  std::string bytes;
  {
    google::protobuf::io::StringOutputStream stream(&bytes);
    google::protobuf::io::CodedOutputStream out(&stream);
    fill(&out);
  }
  return bytes;
}

}  // namespace

std::string GrpcErrorDetails(const Status& status) {
  const std::string error_info = Encode([&](auto* out) {
    PutLengthDelimited(out, 1, ReasonOf(status));  // ErrorInfo.reason
    PutLengthDelimited(out, 2, "fabloc.v1");       // ErrorInfo.domain
  });
  const std::string any = Encode([&](auto* out) {
    PutLengthDelimited(out, 1, "type.googleapis.com/google.rpc.ErrorInfo");  // Any.type_url
    PutLengthDelimited(out, 2, error_info);                                 // Any.value
  });
  return Encode([&](auto* out) {
    out->WriteTag(1 << 3 | 0);  // Status.code
    out->WriteVarint64(static_cast<uint64_t>(static_cast<int64_t>(ToGrpcCode(status.code()))));
    PutLengthDelimited(out, 2, status.message());  // Status.message
    PutLengthDelimited(out, 3, any);               // Status.details
  });
}

grpc::Status ToGrpcStatus(const Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(ToGrpcCode(status.code()), status.message(), GrpcErrorDetails(status));
}

}  // namespace fabloc::server
