// Conversions between the core's plain scan types (core/scan.h) and their proto messages.
//
// The client sends core LabelledScans (read from CSV files) as fabloc.v1 messages. These are
// field-by-field copies; nothing is validated here (the server validates).
#pragma once

#include "core/scan.h"
#include "fabloc/v1/localizer.pb.h"

namespace fabloc::client {

void ToProto(const Reading& reading, fabloc::v1::Reading* out);
void ToProto(const Location& location, fabloc::v1::Location* out);
void ToProto(const LabelledScan& scan, fabloc::v1::LabelledScan* out);

}  // namespace fabloc::client
