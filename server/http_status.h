// Translating fabloc::Status into an HTTP status code and the JSON error body of the facade.
//
// Every HTTP error carries {"error": {"code": "NOT_FOUND", "reason": "SITE_NOT_FOUND", "message":
// "..."}}, the same code name, reason (server/error_reason.h) and message a gRPC client gets.
// RESOURCE_EXHAUSTED (queue full, training slots taken) and UNAVAILABLE answer 503 and want a
// Retry-After header (RetryAfterSeconds).
#pragma once

#include <string>

#include "core/status.h"

namespace fabloc::server {

// 200 for OK; 400, 401, 403, 404, 409, 499, 500, 501, 503, 504 for the errors.
int HttpStatusCode(StatusCode code);

// Seconds for a Retry-After header, or 0 when the answer should carry none.
int RetryAfterSeconds(StatusCode code);

// {"error":{"code":"INVALID_ARGUMENT","reason":"INVALID_ARGUMENT","message":"..."}} (valid JSON whatever the message holds).
std::string ErrorJson(const Status& status);

}  // namespace fabloc::server
