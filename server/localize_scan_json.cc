// LocalizeScanJson: a reader of the common localize body that bails out on anything unusual.
#include "server/localize_scan_json.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <string>
#include <system_error>
#include <vector>

#include "server/proto_convert.h"
#include "server/request_validation.h"

namespace fabloc::server {
namespace {

class ScanReader {
 public:
  explicit ScanReader(std::string_view json) : s_(json) {}

  bool Read(std::string_view path_site, LocalizeScan* scan) {
    int answer = 0;
    int32_t top_k = 0;
    size_t readings = 0;
    scan->track_token.clear();
    scan->timestamp_ms = 0;
    if (!Take('{')) return false;
    if (!Take('}')) {
      uint32_t seen = 0;
      do {
        std::string_view key;
        if (!PlainString(&key) || !Take(':')) return false;
        const Field field = FieldOf(key);
        if (field == kUnknown || (seen & (1u << field)) != 0) return false;
        seen |= 1u << field;
        bool ok = false;
        std::string_view text;
        switch (field) {
          case kSite:
            ok = PlainString(&text) && (text.empty() || text == path_site);
            break;
          case kReadings: ok = ReadReadings(scan, &readings); break;
          case kTopK: ok = NumberToken(&text) && Integer(text, &top_k); break;
          case kAnswer: ok = ReadAnswer(&answer); break;
          case kTrackToken:
            ok = PlainString(&text);
            if (ok) scan->track_token.assign(text);
            break;
          case kTimestampMs:
            ok = (At('"') ? PlainString(&text) : NumberToken(&text)) &&
                 Integer(text, &scan->timestamp_ms);
            break;
          case kUnknown: break;
        }
        if (!ok) return false;
      } while (Take(','));
      if (!Take('}')) return false;
    }
    Space();
    if (pos_ != s_.size()) return false;
    // The service's checks: the general path refuses what fails them, with its own message.
    scan->readings.resize(readings);
    if (readings == 0 || readings > kMaxReadingsPerScan) return false;
    for (const Reading& r : scan->readings) {
      if (!ValidateReading(r.bssid, r.rssi_dbm, "").ok()) return false;
    }
    if (RepeatedBssid(scan->readings)) return false;
    StatusOr<LocalizeOptions> options = LocalizeOptionsOf(answer, top_k);
    if (!options.ok()) return false;
    scan->options = *options;
    scan->site.assign(path_site);
    return true;
  }

 private:
  // LocalizeRequest's fields (tests/server/localize_scan_json_test.cc checks that these are all).
  enum Field { kSite, kReadings, kTopK, kAnswer, kTrackToken, kTimestampMs, kUnknown };
  static Field FieldOf(std::string_view key) {
    if (key == "readings") return kReadings;
    if (key == "site") return kSite;
    if (key == "topK" || key == "top_k") return kTopK;
    if (key == "answer") return kAnswer;
    if (key == "trackToken" || key == "track_token") return kTrackToken;
    if (key == "timestampMs" || key == "timestamp_ms") return kTimestampMs;
    return kUnknown;
  }

  // A list of {bssid, rssiDbm} objects, read into scan->readings from its start (its elements are
  // reused), their count in `count`.
  bool ReadReadings(LocalizeScan* scan, size_t* count) {
    if (!Take('[')) return false;
    if (Take(']')) return true;
    std::vector<Reading>& out = scan->readings;
    do {
      if (*count == out.size()) out.emplace_back();
      Reading& reading = out[*count];
      ++*count;
      if (!Take('{')) return false;
      bool has_bssid = false;
      bool has_rssi = false;
      do {
        std::string_view key;
        if (!PlainString(&key) || !Take(':')) return false;
        if (key == "bssid" && !has_bssid) {
          std::string_view bssid;
          if (!PlainString(&bssid)) return false;
          reading.bssid.assign(bssid);
          has_bssid = true;
        } else if ((key == "rssiDbm" || key == "rssi_dbm") && !has_rssi) {
          std::string_view text;
          if (!NumberToken(&text) || !Double(text, &reading.rssi_dbm)) return false;
          has_rssi = true;
        } else {
          return false;
        }
      } while (Take(','));
      if (!Take('}') || !has_bssid || !has_rssi) return false;
    } while (Take(','));
    return Take(']');
  }

  bool ReadAnswer(int* answer) {
    std::string_view text;
    if (At('"')) {
      v1::AnswerMode mode;
      if (!PlainString(&text) || !v1::AnswerMode_Parse(std::string(text), &mode)) return false;
      *answer = mode;
      return true;
    }
    int32_t number = 0;
    if (!NumberToken(&text) || !Integer(text, &number)) return false;
    *answer = number;
    return true;
  }

  void Space() {
    while (pos_ < s_.size() &&
           (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r')) {
      ++pos_;
    }
  }
  bool At(char c) {
    Space();
    return pos_ < s_.size() && s_[pos_] == c;
  }
  bool Take(char c) {
    if (!At(c)) return false;
    ++pos_;
    return true;
  }
  // A string of printable ASCII without escapes; its contents in `out`.
  bool PlainString(std::string_view* out) {
    if (!Take('"')) return false;
    const size_t start = pos_;
    for (; pos_ < s_.size(); ++pos_) {
      const unsigned char c = static_cast<unsigned char>(s_[pos_]);
      if (c == '"') {
        *out = s_.substr(start, pos_ - start);
        ++pos_;
        return true;
      }
      if (c == '\\' || c < 0x20 || c >= 0x80) return false;
    }
    return false;
  }
  size_t Digits() {
    const size_t from = pos_;
    while (pos_ < s_.size() && s_[pos_] >= '0' && s_[pos_] <= '9') ++pos_;
    return pos_ - from;
  }
  // A number token of RFC 8259's grammar.
  bool NumberToken(std::string_view* out) {
    Space();
    const size_t start = pos_;
    if (pos_ < s_.size() && s_[pos_] == '-') ++pos_;
    const size_t int_start = pos_;
    const size_t int_digits = Digits();
    if (int_digits == 0 || (int_digits > 1 && s_[int_start] == '0')) return false;
    if (pos_ < s_.size() && s_[pos_] == '.') {
      ++pos_;
      if (Digits() == 0) return false;
    }
    if (pos_ < s_.size() && (s_[pos_] == 'e' || s_[pos_] == 'E')) {
      ++pos_;
      if (pos_ < s_.size() && (s_[pos_] == '+' || s_[pos_] == '-')) ++pos_;
      if (Digits() == 0) return false;
    }
    *out = s_.substr(start, pos_ - start);
    return true;
  }
  // As the general reader reads a number: all of `text`, and a double must be finite. An integer
  // written with a fraction or an exponent is left to it.
  static bool Double(std::string_view text, double* value) {
    const char* end = text.data() + text.size();
    auto [ptr, ec] = std::from_chars(text.data(), end, *value);
    return ec == std::errc() && ptr == end && std::isfinite(*value);
  }
  template <typename T>
  static bool Integer(std::string_view text, T* value) {
    const char* end = text.data() + text.size();
    auto [ptr, ec] = std::from_chars(text.data(), end, *value);
    return !text.empty() && ec == std::errc() && ptr == end;
  }

  const std::string_view s_;
  size_t pos_ = 0;
};

}  // namespace

bool DecodeLocalizeScan(std::string_view body, std::string_view path_site, LocalizeScan* scan) {
  return ScanReader(body).Read(path_site, scan);
}

}  // namespace fabloc::server
