// Field-by-field copies between core scan types and fabloc.v1 messages.
#include "client/proto_convert.h"

namespace fabloc::client {

void ToProto(const Reading& reading, fabloc::v1::Reading* out) {
  out->set_bssid(reading.bssid);
  out->set_rssi_dbm(reading.rssi_dbm);
}

void ToProto(const Location& location, fabloc::v1::Location* out) {
  out->set_building(location.building);
  out->set_floor(location.floor);
  out->set_x(location.x);
  out->set_y(location.y);
}

void ToProto(const LabelledScan& scan, fabloc::v1::LabelledScan* out) {
  out->mutable_readings()->Reserve(static_cast<int>(scan.readings.size()));
  for (const Reading& reading : scan.readings) ToProto(reading, out->add_readings());
  ToProto(scan.location, out->mutable_location());
  out->set_user_id(scan.user_id);
  out->set_phone_id(scan.phone_id);
  out->set_timestamp(scan.timestamp);
}

}  // namespace fabloc::client
