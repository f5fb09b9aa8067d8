// TrainingInput: gathering and checking a Train call's input.
#include "server/training_input.h"

#include <atomic>
#include <utility>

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

namespace {
std::atomic<size_t> pending_readings{0};
}  // namespace

TrainingInput::~TrainingInput() { pending_readings.fetch_sub(readings_); }

TrainingInput::TrainingInput(TrainingInput&& other) noexcept
    : limits_(other.limits_),
      readings_(std::exchange(other.readings_, 0)),
      has_header_(other.has_header_),
      site_(std::move(other.site_)),
      options_(std::move(other.options_)),
      scans_(std::move(other.scans_)),
      messages_(other.messages_) {}

TrainingInput& TrainingInput::operator=(TrainingInput&& other) noexcept {
  if (this != &other) {
    pending_readings.fetch_sub(readings_);
    limits_ = other.limits_;
    readings_ = std::exchange(other.readings_, 0);
    has_header_ = other.has_header_;
    site_ = std::move(other.site_);
    options_ = std::move(other.options_);
    scans_ = std::move(other.scans_);
    messages_ = other.messages_;
  }
  return *this;
}

size_t TrainingInput::PendingReadings() { return pending_readings.load(); }

Status TrainingInput::Reserve(size_t scans, size_t readings) {
  if (scans_.size() + scans > limits_.max_scans) {
    return Status::InvalidArgument("scans: more than " + std::to_string(limits_.max_scans) +
                                   " scans in one training");
  }
  if (readings_ + readings > limits_.max_readings) {
    return Status::InvalidArgument("scans: more than " + std::to_string(limits_.max_readings) +
                                   " readings in one training (after scan " +
                                   std::to_string(scans_.size()) + ")");
  }
  const size_t before = pending_readings.fetch_add(readings);
  if (before + readings > limits_.max_pending_readings) {
    pending_readings.fetch_sub(readings);
    return Status::ResourceExhausted("scans: the training uploads in progress already hold " +
                                     std::to_string(before) + " readings (at most " +
                                     std::to_string(limits_.max_pending_readings) +
                                     " at once); retry later");
  }
  readings_ += readings;
  return Status::Ok();
}

Status TrainingInput::AddScans(const google::protobuf::RepeatedPtrField<v1::LabelledScan>& scans) {
  size_t readings = 0;
  for (const v1::LabelledScan& scan : scans) readings += static_cast<size_t>(scan.readings_size());
  FABLOC_RETURN_IF_ERROR(Reserve(static_cast<size_t>(scans.size()), readings));
  return AppendScansFromProto(scans, scans_.size(), &scans_);
}

Status TrainingInput::AddScans(std::vector<LabelledScan> scans) {
  size_t readings = 0;
  for (const LabelledScan& scan : scans) readings += scan.readings.size();
  FABLOC_RETURN_IF_ERROR(Reserve(scans.size(), readings));
  if (scans_.empty()) {
    scans_ = std::move(scans);
  } else {
    scans_.insert(scans_.end(), std::make_move_iterator(scans.begin()),
                  std::make_move_iterator(scans.end()));
  }
  return Status::Ok();
}

}  // namespace fabloc::server
