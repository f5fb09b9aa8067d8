// Translating fabloc::Status into grpc::Status: the one place where internal codes meet gRPC's.
//
// The code keeps its name (INVALID_ARGUMENT stays INVALID_ARGUMENT) and the message passes through
// unchanged, so a gRPC client sees exactly what an HTTP client sees in its error body. The reason
// (server/error_reason.h) travels as the standard rich error model: the status details
// (grpc-status-details-bin) hold a google.rpc.Status whose details are one google.rpc.ErrorInfo
// {reason, domain "fabloc.v1"}, which grpcio-status, grpc-go's status package and others read.
#pragma once

#include <grpcpp/support/status.h>

#include <string>

#include "core/status.h"

namespace fabloc::server {

grpc::StatusCode ToGrpcCode(StatusCode code);
grpc::Status ToGrpcStatus(const Status& status);

// The serialized google.rpc.Status carrying `status`'s code, message and reason.
std::string GrpcErrorDetails(const Status& status);

}  // namespace fabloc::server
