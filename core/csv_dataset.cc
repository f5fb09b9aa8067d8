// UJIIndoorLoc CSV loading; see csv_dataset.h.
//
// The parser walks the text once with memchr and parses numbers with std::from_chars, so the
// bundled 42 MB file parses in a fraction of a second. Fields may be wrapped in double quotes (no
// embedded commas) and surrounded by spaces; lines may end in CRLF.
#include "core/csv_dataset.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <unordered_set>

#include <sys/stat.h>
#include <zlib.h>

namespace fabloc {
namespace {

constexpr double kMinRssi = -150.0;
constexpr double kMaxRssi = 0.0;

enum class ColumnKind { kWap, kLongitude, kLatitude, kFloor, kBuilding, kUserId, kPhoneId, kTimestamp, kIgnored };

struct Column {
  std::string name;
  ColumnKind kind = ColumnKind::kIgnored;
};

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return s;
}

std::string Quoted(std::string_view field) {
  constexpr size_t kMaxShown = 40;
  std::string out = "\"";
  out.append(field.substr(0, kMaxShown));
  if (field.size() > kMaxShown) out.append("...");
  out.append("\"");
  return out;
}

enum class NumberError { kNone, kNotNumber, kNotFinite };

NumberError ParseDouble(std::string_view field, double* out) {
  std::string_view s = Trim(field);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return NumberError::kNotNumber;
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, *out);
  if (ec != std::errc() || ptr != end) return NumberError::kNotNumber;
  if (!std::isfinite(*out)) return NumberError::kNotFinite;
  return NumberError::kNone;
}

// Parses an integer column; "3" and "3.0" are accepted, "3.5" is not.
bool ParseInteger(std::string_view field, int64_t min, int64_t max, int64_t* out, std::string* why) {
  std::string_view s = Trim(field);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, *out);
  if (s.empty() || ec != std::errc() || ptr != end) {
    double d = 0.0;
    NumberError e = ParseDouble(field, &d);
    if (e == NumberError::kNotNumber) { *why = "is not a number"; return false; }
    if (e == NumberError::kNotFinite) { *why = "is not a finite number"; return false; }
    if (d != std::floor(d)) { *why = "is not an integer"; return false; }
    if (d < static_cast<double>(min) || d > static_cast<double>(max)) { *why = "is out of range"; return false; }
    *out = static_cast<int64_t>(d);
  }
  if (*out < min || *out > max) { *why = "is out of range"; return false; }
  return true;
}

ColumnKind KindOf(std::string_view name) {
  if (name.substr(0, 3) == "WAP") return ColumnKind::kWap;
  if (name == "LONGITUDE") return ColumnKind::kLongitude;
  if (name == "LATITUDE") return ColumnKind::kLatitude;
  if (name == "FLOOR") return ColumnKind::kFloor;
  if (name == "BUILDINGID") return ColumnKind::kBuilding;
  if (name == "USERID") return ColumnKind::kUserId;
  if (name == "PHONEID") return ColumnKind::kPhoneId;
  if (name == "TIMESTAMP") return ColumnKind::kTimestamp;
  return ColumnKind::kIgnored;
}

// Splits off the next line (without its terminator) from `rest`.
std::string_view NextLine(std::string_view& rest) {
  const void* nl = std::memchr(rest.data(), '\n', rest.size());
  size_t len = nl ? static_cast<size_t>(static_cast<const char*>(nl) - rest.data()) : rest.size();
  std::string_view line = rest.substr(0, len);
  rest.remove_prefix(nl ? len + 1 : len);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  return line;
}

bool IsBlank(std::string_view line) { return Trim(line).empty() && line.find('"') == std::string_view::npos; }

Status ParseHeader(std::string_view line, std::string_view source, std::vector<Column>* columns) {
  std::string prefix = std::string(source) + " line 1";
  std::unordered_set<std::string> seen;
  size_t start = 0;
  while (true) {
    size_t comma = line.find(',', start);
    std::string_view raw = line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    Column column;
    column.name = std::string(Trim(raw));
    column.kind = KindOf(column.name);
    if (!column.name.empty() && !seen.insert(column.name).second) {
      return Status::InvalidArgument(prefix + " column " + column.name + ": the column appears twice in the header");
    }
    columns->push_back(std::move(column));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  bool has_wap = false;
  for (const Column& c : *columns) has_wap = has_wap || c.kind == ColumnKind::kWap;
  if (!has_wap) {
    return Status::InvalidArgument(prefix + ": the header has no access point column (names starting with WAP)");
  }
  for (const char* required : {"LONGITUDE", "LATITUDE", "FLOOR", "BUILDINGID"}) {
    if (!seen.count(required)) {
      return Status::InvalidArgument(prefix + " column " + required + ": required column is missing from the header");
    }
  }
  return Status::Ok();
}

// Parses one data row into `scan`.
Status ParseRow(std::string_view line, size_t line_no, const std::vector<Column>& columns, std::string_view source,
                LabelledScan* scan) {
  auto error = [&](const std::string& column, const std::string& what) {
    return Status::InvalidArgument(std::string(source) + " line " + std::to_string(line_no) + " column " + column +
                                   ": " + what);
  };
  const char* p = line.data();
  const char* end = line.data() + line.size();
  size_t index = 0;
  while (true) {
    const char* field_end = p;
    while (field_end != end && *field_end != ',') ++field_end;  // fields are short: no memchr
    bool comma = field_end != end;
    std::string_view field(p, static_cast<size_t>(field_end - p));
    if (index >= columns.size()) {
      return error(std::to_string(index + 1),
                   "extra field beyond the " + std::to_string(columns.size()) + " columns of the header");
    }
    const Column& column = columns[index];
    if (column.kind == ColumnKind::kWap && field == "100") {
      // The common case by far: not heard.
    } else if (column.kind == ColumnKind::kWap || column.kind == ColumnKind::kLongitude ||
        column.kind == ColumnKind::kLatitude) {
      double value = 0.0;
      NumberError e = ParseDouble(field, &value);
      if (e == NumberError::kNotNumber) return error(column.name, Quoted(field) + " is not a number");
      if (e == NumberError::kNotFinite) return error(column.name, Quoted(field) + " is not a finite number");
      if (column.kind == ColumnKind::kWap) {
        if (value != kUjiNotHeard) {
          if (value < kMinRssi || value > kMaxRssi) {
            return error(column.name, Quoted(field) + " is out of range: RSSI must be in [-150, 0] dBm or 100 (not heard)");
          }
          scan->readings.push_back(Reading{column.name, value});
        }
      } else if (column.kind == ColumnKind::kLongitude) {
        scan->location.x = value;
      } else {
        scan->location.y = value;
      }
    } else if (column.kind != ColumnKind::kIgnored) {
      int64_t value = 0;
      std::string why;
      bool is_timestamp = column.kind == ColumnKind::kTimestamp;
      int64_t min = is_timestamp ? std::numeric_limits<int64_t>::min() : std::numeric_limits<int32_t>::min();
      int64_t max = is_timestamp ? std::numeric_limits<int64_t>::max() : std::numeric_limits<int32_t>::max();
      if (!ParseInteger(field, min, max, &value, &why)) return error(column.name, Quoted(field) + " " + why);
      switch (column.kind) {
        case ColumnKind::kFloor: scan->location.floor = static_cast<int32_t>(value); break;
        case ColumnKind::kBuilding: scan->location.building = static_cast<int32_t>(value); break;
        case ColumnKind::kUserId: scan->user_id = static_cast<int32_t>(value); break;
        case ColumnKind::kPhoneId: scan->phone_id = static_cast<int32_t>(value); break;
        default: scan->timestamp = value; break;
      }
    }
    ++index;
    if (!comma) break;
    p = field_end + 1;
  }
  if (index != columns.size()) {
    return error(columns[index].name.empty() ? std::to_string(index + 1) : columns[index].name,
                 "missing: the row has " + std::to_string(index) + " fields, the header " +
                     std::to_string(columns.size()));
  }
  return Status::Ok();
}

Status Gunzip(const std::string& compressed, const std::string& path, std::string* out) {
  z_stream zs{};
  if (inflateInit2(&zs, 16 + MAX_WBITS) != Z_OK) return Status::Internal(path + ": cannot initialise zlib");
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data()));
  zs.avail_in = static_cast<uInt>(compressed.size());
  if (compressed.size() >= 4) {  // ISIZE trailer: the uncompressed size mod 2^32, a reservation hint.
    const auto* t = reinterpret_cast<const unsigned char*>(compressed.data() + compressed.size() - 4);
    uint32_t isize = t[0] | (t[1] << 8) | (t[2] << 16) | (static_cast<uint32_t>(t[3]) << 24);
    // Deflate expands at most 1032:1; a larger claim is a corrupt (or hostile) trailer.
    constexpr size_t kMaxDeflateRatio = 1032;
    if (isize < (1u << 30) && isize / kMaxDeflateRatio <= compressed.size()) out->reserve(isize);
  }
  Status status;
  while (true) {
    if (out->size() == out->capacity()) out->reserve(std::max<size_t>(out->capacity() * 2, 1 << 16));
    size_t old = out->size();
    out->resize(out->capacity());
    zs.next_out = reinterpret_cast<Bytef*>(out->data() + old);
    zs.avail_out = static_cast<uInt>(std::min<size_t>(out->size() - old, 1u << 30));
    int rc = inflate(&zs, Z_NO_FLUSH);
    out->resize(static_cast<size_t>(reinterpret_cast<char*>(zs.next_out) - out->data()));
    if (rc == Z_STREAM_END) {
      if (zs.avail_in == 0) break;
      // Another gzip member follows (as `cat a.gz b.gz` makes).
      if (zs.avail_in < 2 || zs.next_in[0] != 0x1f || zs.next_in[1] != 0x8b) {
        status = Status::InvalidArgument(path + ": trailing garbage after the gzip data");
        break;
      }
      inflateReset(&zs);
      continue;
    }
    if (rc == Z_BUF_ERROR && zs.avail_in == 0) {
      status = Status::InvalidArgument(path + ": truncated gzip data");
      break;
    }
    if (rc != Z_OK && rc != Z_BUF_ERROR) {
      status = Status::InvalidArgument(path + ": corrupt gzip data (" + (zs.msg ? zs.msg : "zlib error " + std::to_string(rc)) + ")");
      break;
    }
  }
  inflateEnd(&zs);
  return status;
}

}  // namespace

StatusOr<std::vector<LabelledScan>> ParseUjiCsv(std::string_view text, std::string_view source_name) {
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  std::string_view rest = text;
  std::string_view header = NextLine(rest);
  if (IsBlank(header)) {
    return Status::InvalidArgument(std::string(source_name) + " line 1: empty file (no header row)");
  }
  std::vector<Column> columns;
  FABLOC_RETURN_IF_ERROR(ParseHeader(header, source_name, &columns));

  size_t wap_columns = 0;
  for (const Column& c : columns) wap_columns += c.kind == ColumnKind::kWap;
  std::vector<LabelledScan> scans;
  scans.reserve(text.size() / (columns.size() * 4 + 1) + 1);
  size_t line_no = 1;
  while (!rest.empty()) {
    std::string_view line = NextLine(rest);
    ++line_no;
    if (IsBlank(line)) {
      std::string_view after = rest;
      bool only_blank_left = true;
      while (!after.empty() && only_blank_left) only_blank_left = IsBlank(NextLine(after));
      if (only_blank_left) break;
      return Status::InvalidArgument(std::string(source_name) + " line " + std::to_string(line_no) + " column " +
                                     columns[0].name + ": empty row");
    }
    LabelledScan scan;
    scan.readings.reserve(std::min<size_t>(wap_columns, 64));
    FABLOC_RETURN_IF_ERROR(ParseRow(line, line_no, columns, source_name, &scan));
    scans.push_back(std::move(scan));
  }
  if (scans.empty()) {
    return Status::InvalidArgument(std::string(source_name) + " line 2: no data rows after the header");
  }
  return scans;
}

StatusOr<std::string> ReadMaybeGzipFile(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    int err = errno;
    std::string message = path + ": cannot open: " + std::strerror(err);
    if (err == ENOENT) return Status::NotFound(message);
    if (err == EACCES) return Status::PermissionDenied(message);
    return Status::InvalidArgument(message);
  }
  std::string data;
  struct stat st {};
  if (fstat(fileno(f), &st) == 0 && S_ISREG(st.st_mode)) data.reserve(static_cast<size_t>(st.st_size));
  char buffer[1 << 16];
  size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, f)) > 0) data.append(buffer, n);
  bool failed = std::ferror(f);
  int err = errno;
  std::fclose(f);
  if (failed) return Status::InvalidArgument(path + ": cannot read: " + std::strerror(err));
  if (data.size() < 2 || static_cast<unsigned char>(data[0]) != 0x1f || static_cast<unsigned char>(data[1]) != 0x8b) {
    return data;
  }
  std::string text;
  FABLOC_RETURN_IF_ERROR(Gunzip(data, path, &text));
  return text;
}

StatusOr<std::vector<LabelledScan>> LoadUjiCsvFile(const std::string& path) {
  StatusOr<std::string> text = ReadMaybeGzipFile(path);
  if (!text.ok()) return text.status();
  return ParseUjiCsv(*text, path);
}

}  // namespace fabloc
