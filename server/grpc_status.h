// Translating fabloc::Status into grpc::Status: the one place where internal codes meet gRPC's.
//
// The code keeps its name (INVALID_ARGUMENT stays INVALID_ARGUMENT) and the message passes through
// unchanged, so a gRPC client sees exactly what an HTTP client sees in its error body.
#pragma once

#include <grpcpp/support/status.h>

#include "core/status.h"

namespace fabloc::server {

grpc::StatusCode ToGrpcCode(StatusCode code);
grpc::Status ToGrpcStatus(const Status& status);

}  // namespace fabloc::server
