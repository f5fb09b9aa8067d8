// Turning what a remote call returned into a fabloc::Status: gRPC statuses, HTTP error responses.
//
// The server maps its Status to a gRPC code and to an HTTP status with a body
// {"error":{"code":"NOT_FOUND","reason":"SITE_NOT_FOUND","message":"..."}} (gRPC: the reason in a
// google.rpc.ErrorInfo of the status details); these functions undo that, so callers see the
// same code, reason and message whichever protocol they used.
#pragma once

#include <optional>
#include <string_view>

#include <grpcpp/support/status.h>

#include "core/status.h"

namespace fabloc::client {

// The code named `name` ("NOT_FOUND"), or nullopt for an unknown name.
std::optional<StatusCode> StatusCodeFromName(std::string_view name);

// The code an HTTP status stands for when the body names none (404 -> NOT_FOUND, 503 -> UNAVAILABLE).
StatusCode StatusCodeFromHttp(int http_status);

// OK for an OK status; otherwise the same code, message and reason. UNAVAILABLE messages get `address`
// prepended, since gRPC's own text does not always name it.
Status FromGrpcStatus(const grpc::Status& status, std::string_view address);

// A non-2xx response: the code, reason and message of its error body when it has one, else a code from
// the HTTP status and the body's first line.
Status FromHttpError(int http_status, std::string_view body);

// The ErrorInfo.reason inside serialized google.rpc.Status details, or empty when there is none.
std::string ReasonFromGrpcDetails(std::string_view details);

}  // namespace fabloc::client
