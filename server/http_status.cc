// Translating fabloc::Status into HTTP codes and JSON error bodies.
#include "server/http_status.h"

#include <nlohmann/json.hpp>

#include "server/error_reason.h"

namespace fabloc::server {

int HttpStatusCode(StatusCode code) {
  switch (code) {
    case StatusCode::kOk: return 200;
    case StatusCode::kInvalidArgument: return 400;
    case StatusCode::kFailedPrecondition: return 400;
    case StatusCode::kUnauthenticated: return 401;
    case StatusCode::kPermissionDenied: return 403;
    case StatusCode::kNotFound: return 404;
    case StatusCode::kAlreadyExists: return 409;
    case StatusCode::kAborted: return 409;
    case StatusCode::kCancelled: return 499;
    case StatusCode::kUnimplemented: return 501;
    case StatusCode::kResourceExhausted: return 503;
    case StatusCode::kUnavailable: return 503;
    case StatusCode::kDeadlineExceeded: return 504;
    case StatusCode::kInternal: return 500;
    case StatusCode::kDataLoss: return 500;
  }
  return 500;
}

int RetryAfterSeconds(StatusCode code) {
  return code == StatusCode::kResourceExhausted || code == StatusCode::kUnavailable ? 1 : 0;
}

std::string ErrorJson(const Status& status) {
  // Ordered: code, reason, message, as the documents show them.
  nlohmann::ordered_json body = {
      {"error", {{"code", StatusCodeName(status.code())},
                 {"reason", ReasonOf(status)},
                 {"message", status.message()}}}};
  return body.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

}  // namespace fabloc::server
