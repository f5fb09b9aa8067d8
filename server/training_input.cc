// TrainingInput: gathering and checking a Train call's input.
#include "server/training_input.h"

#include "server/proto_convert.h"
#include "server/request_validation.h"

namespace fabloc::server {

Status TrainingInput::SetHeader(std::string_view site, const v1::TrainOptions& options) {
  if (has_header_) {
    return Status::InvalidArgument("header: a Train stream carries one header, in its first message");
  }
  FABLOC_RETURN_IF_ERROR(ValidateSiteName(site, "header.site"));
  has_header_ = true;
  site_ = std::string(site);
  options_ = options;
  return Status::Ok();
}

Status TrainingInput::AddMessage(const v1::TrainRequest& message) {
  const size_t index = messages_++;
  if (index == 0) {
    if (!message.has_header()) {
      return Status::InvalidArgument(
          "header: missing; the first message of a Train stream must carry header.site");
    }
    FABLOC_RETURN_IF_ERROR(SetHeader(message.header().site(), message.header().options()));
  } else if (message.has_header() && message.header().site() != site_) {
    return Status::InvalidArgument("message " + std::to_string(index) + ": header.site '" +
                                   message.header().site().substr(0, 64) +
                                   "' differs from the stream's site '" + site_ + "'");
  }
  return AddScans(message.scans());
}

Status TrainingInput::CheckSize(size_t adding) const {
  if (scans_.size() + adding > kMaxTrainingScans) {
    return Status::InvalidArgument("scans: more than " + std::to_string(kMaxTrainingScans) +
                                   " scans in one training");
  }
  return Status::Ok();
}

Status TrainingInput::AddScans(const google::protobuf::RepeatedPtrField<v1::LabelledScan>& scans) {
  FABLOC_RETURN_IF_ERROR(CheckSize(static_cast<size_t>(scans.size())));
  return AppendScansFromProto(scans, scans_.size(), &scans_);
}

Status TrainingInput::AddScans(std::vector<LabelledScan> scans) {
  FABLOC_RETURN_IF_ERROR(CheckSize(scans.size()));
  if (scans_.empty()) {
    scans_ = std::move(scans);
  } else {
    scans_.insert(scans_.end(), std::make_move_iterator(scans.begin()),
                  std::make_move_iterator(scans.end()));
  }
  return Status::Ok();
}

}  // namespace fabloc::server
