// ProtoJson: a strict RFC 8259 reader and a direct writer for the proto3 JSON mapping.
#include "server/proto_json.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <system_error>
#include <vector>

#include <google/protobuf/descriptor.h>

namespace fabloc::server {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::EnumValueDescriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;

// Nesting of messages (and of lists in them) a document may have; the API's messages nest 3 deep.
constexpr int kMaxDepth = 64;

constexpr char kBase64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

bool IsWellKnownType(const Descriptor* d) {
  return d->file()->package() == "google.protobuf";
}

const char* TypeName(char first) {
  switch (first) {
    case '{': return "an object";
    case '[': return "a list";
    case '"': return "a string";
    case 't':
    case 'f': return "a boolean";
    case 'n': return "null";
    default: return "a number";
  }
}

// The field called `key` by its proto name or its JSON name. The API's messages have a dozen
// fields or fewer, so a scan beats a map.
const FieldDescriptor* FieldNamed(const Descriptor* descriptor, const std::string& key) {
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const FieldDescriptor* field = descriptor->field(i);
    if (field->json_name() == key || field->name() == key) return field;
  }
  return nullptr;
}

// 's' in single quotes, cut to 64 bytes, for error messages.
std::string Quoted(std::string_view s) {
  std::string out;
  out.reserve(std::min<size_t>(s.size(), 64) + 5);
  out.push_back('\'');
  out.append(s.substr(0, 64));
  if (s.size() > 64) out.append("...");
  out.push_back('\'');
  return out;
}

// One step of the path to the value being read, for error messages.
struct PathStep {
  const FieldDescriptor* field;
  int index;  // element of a repeated field, or -1
};

class Reader {
 public:
  Reader(std::string_view json, std::string_view what) : s_(json), what_(what) {}

  Status ReadDocument(Message* message) {
    SkipSpace();
    if (pos_ == s_.size()) return Status::Ok();  // an empty body reads as {}
    if (s_[pos_] != '{') {
      return Syntax(std::string("expected a JSON object, got ") + TypeName(s_[pos_]));
    }
    FABLOC_RETURN_IF_ERROR(ReadMessage(message, 0));
    SkipSpace();
    if (pos_ != s_.size()) return Syntax("unexpected data after the JSON object");
    return Status::Ok();
  }

 private:
  // ---- errors ----
  std::string Path() const {
    std::string out;
    for (const PathStep& step : path_) {
      if (!out.empty()) out += '.';
      out += step.field->name();
      if (step.index >= 0) {
        out += '[';
        out += std::to_string(step.index);
        out += ']';
      }
    }
    return out;
  }
  Status Syntax(const std::string& problem) const {
    std::string where = path_.empty() ? "" : " (in " + Path() + ")";
    return Status::InvalidArgument(std::string(what_) + ": not valid JSON at byte " +
                                   std::to_string(pos_) + where + ": " + problem);
  }
  Status FieldError(const std::string& problem) const {
    return Status::InvalidArgument(std::string(what_) + ": " + Path() + ": " + problem);
  }

  // ---- lexing ----
  void SkipSpace() {
    while (pos_ < s_.size()) {
      const char c = s_[pos_];
      if (c != ' ' && c != '\t' && c != '\n' && c != '\r') return;
      ++pos_;
    }
  }
  bool Peek(char* c) {
    SkipSpace();
    if (pos_ == s_.size()) return false;
    *c = s_[pos_];
    return true;
  }
  Status Expect(char want) {
    char c;
    if (!Peek(&c)) return Syntax(std::string("expected '") + want + "', got the end of the input");
    if (c != want) return Syntax(std::string("expected '") + want + "'");
    ++pos_;
    return Status::Ok();
  }
  bool Literal(std::string_view word) {
    if (s_.substr(pos_, word.size()) != word) return false;
    pos_ += word.size();
    return true;
  }

  // Reads a string (the opening quote at pos_) into `out`, decoding escapes and checking UTF-8.
  Status ReadString(std::string* out) {
    out->clear();
    ++pos_;  // the opening quote
    for (;;) {
      const size_t start = pos_;
      while (pos_ < s_.size()) {
        const unsigned char c = static_cast<unsigned char>(s_[pos_]);
        if (c == '"' || c == '\\' || c < 0x20 || c >= 0x80) break;
        ++pos_;
      }
      out->append(s_.data() + start, pos_ - start);
      if (pos_ == s_.size()) return Syntax("unterminated string");
      const unsigned char c = static_cast<unsigned char>(s_[pos_]);
      if (c == '"') {
        ++pos_;
        return Status::Ok();
      }
      if (c < 0x20) {
        char buf[96];
        std::snprintf(buf, sizeof buf,
                      "raw control character U+%04X in a string (RFC 8259: escape it, e.g. \\u%04x)",
                      c, c);
        return Syntax(buf);
      }
      if (c >= 0x80) {
        FABLOC_RETURN_IF_ERROR(ReadUtf8Sequence(out));
        continue;
      }
      FABLOC_RETURN_IF_ERROR(ReadEscape(out));
    }
  }

  Status ReadUtf8Sequence(std::string* out) {
    const unsigned char lead = static_cast<unsigned char>(s_[pos_]);
    size_t length = 0;
    uint32_t code = 0;
    if (lead >= 0xc2 && lead <= 0xdf) {
      length = 2;
      code = lead & 0x1f;
    } else if (lead >= 0xe0 && lead <= 0xef) {
      length = 3;
      code = lead & 0x0f;
    } else if (lead >= 0xf0 && lead <= 0xf4) {
      length = 4;
      code = lead & 0x07;
    } else {
      return Syntax("invalid UTF-8 in a string");
    }
    if (pos_ + length > s_.size()) return Syntax("invalid UTF-8 in a string (truncated sequence)");
    for (size_t i = 1; i < length; ++i) {
      const unsigned char c = static_cast<unsigned char>(s_[pos_ + i]);
      if ((c & 0xc0) != 0x80) return Syntax("invalid UTF-8 in a string");
      code = (code << 6) | (c & 0x3f);
    }
    const bool overlong = (length == 3 && code < 0x800) || (length == 4 && code < 0x10000);
    if (overlong || code > 0x10ffff || (code >= 0xd800 && code <= 0xdfff)) {
      return Syntax("invalid UTF-8 in a string");
    }
    out->append(s_.data() + pos_, length);
    pos_ += length;
    return Status::Ok();
  }

  Status ReadHex4(uint32_t* value) {
    if (pos_ + 4 > s_.size()) return Syntax("truncated \\u escape");
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) {
      const char c = s_[pos_ + i];
      v <<= 4;
      if (c >= '0' && c <= '9') {
        v |= static_cast<uint32_t>(c - '0');
      } else if (c >= 'a' && c <= 'f') {
        v |= static_cast<uint32_t>(c - 'a' + 10);
      } else if (c >= 'A' && c <= 'F') {
        v |= static_cast<uint32_t>(c - 'A' + 10);
      } else {
        return Syntax("bad hex digit in a \\u escape");
      }
    }
    pos_ += 4;
    *value = v;
    return Status::Ok();
  }

  Status ReadEscape(std::string* out) {
    ++pos_;  // the backslash
    if (pos_ == s_.size()) return Syntax("unterminated string");
    const char e = s_[pos_++];
    switch (e) {
      case '"': out->push_back('"'); return Status::Ok();
      case '\\': out->push_back('\\'); return Status::Ok();
      case '/': out->push_back('/'); return Status::Ok();
      case 'b': out->push_back('\b'); return Status::Ok();
      case 'f': out->push_back('\f'); return Status::Ok();
      case 'n': out->push_back('\n'); return Status::Ok();
      case 'r': out->push_back('\r'); return Status::Ok();
      case 't': out->push_back('\t'); return Status::Ok();
      case 'u': break;
      default: --pos_; return Syntax(std::string("bad escape \\") + e + " in a string");
    }
    uint32_t code;
    FABLOC_RETURN_IF_ERROR(ReadHex4(&code));
    if (code >= 0xdc00 && code <= 0xdfff) return Syntax("lone low surrogate in a \\u escape");
    if (code >= 0xd800 && code <= 0xdbff) {
      if (!Literal("\\u")) return Syntax("high surrogate without its low half in a \\u escape");
      uint32_t low;
      FABLOC_RETURN_IF_ERROR(ReadHex4(&low));
      if (low < 0xdc00 || low > 0xdfff) return Syntax("high surrogate without its low half");
      code = 0x10000 + ((code - 0xd800) << 10) + (low - 0xdc00);
    }
    AppendUtf8(code, out);
    return Status::Ok();
  }

  static void AppendUtf8(uint32_t code, std::string* out) {
    if (code < 0x80) {
      out->push_back(static_cast<char>(code));
    } else if (code < 0x800) {
      out->push_back(static_cast<char>(0xc0 | (code >> 6)));
      out->push_back(static_cast<char>(0x80 | (code & 0x3f)));
    } else if (code < 0x10000) {
      out->push_back(static_cast<char>(0xe0 | (code >> 12)));
      out->push_back(static_cast<char>(0x80 | ((code >> 6) & 0x3f)));
      out->push_back(static_cast<char>(0x80 | (code & 0x3f)));
    } else {
      out->push_back(static_cast<char>(0xf0 | (code >> 18)));
      out->push_back(static_cast<char>(0x80 | ((code >> 12) & 0x3f)));
      out->push_back(static_cast<char>(0x80 | ((code >> 6) & 0x3f)));
      out->push_back(static_cast<char>(0x80 | (code & 0x3f)));
    }
  }

  // A JSON number token at pos_ (RFC 8259 grammar); sets `integral` when it has no fraction or
  // exponent.
  Status ReadNumberToken(std::string_view* token, bool* integral) {
    const size_t start = pos_;
    if (pos_ < s_.size() && s_[pos_] == '-') ++pos_;
    auto digits = [&] {
      const size_t from = pos_;
      while (pos_ < s_.size() && s_[pos_] >= '0' && s_[pos_] <= '9') ++pos_;
      return pos_ - from;
    };
    const size_t int_start = pos_;
    const size_t int_digits = digits();
    if (int_digits == 0) return Syntax("expected a value");
    if (int_digits > 1 && s_[int_start] == '0') return Syntax("a number with a leading zero");
    *integral = true;
    if (pos_ < s_.size() && s_[pos_] == '.') {
      ++pos_;
      if (digits() == 0) return Syntax("a number with no digits after its '.'");
      *integral = false;
    }
    if (pos_ < s_.size() && (s_[pos_] == 'e' || s_[pos_] == 'E')) {
      ++pos_;
      if (pos_ < s_.size() && (s_[pos_] == '+' || s_[pos_] == '-')) ++pos_;
      if (digits() == 0) return Syntax("a number with no digits in its exponent");
      *integral = false;
    }
    *token = s_.substr(start, pos_ - start);
    return Status::Ok();
  }

  // ---- numbers, from a number token or a string's contents ----
  static bool ParseDouble(std::string_view text, double* value) {
    if (text.empty() || text.front() == '+') return false;
    const char* end = text.data() + text.size();
    auto [ptr, ec] = std::from_chars(text.data(), end, *value);
    return ec == std::errc() && ptr == end && std::isfinite(*value);
  }

  // An integer of [min, max] from `text`: digits, or a number with an integral value (1e3, 5.0).
  template <typename T>
  Status ParseInteger(std::string_view text, T* value) {
    const char* end = text.data() + text.size();
    if (!text.empty() && text.front() != '+') {
      auto [ptr, ec] = std::from_chars(text.data(), end, *value);
      if (ec == std::errc() && ptr == end) return Status::Ok();
      if (ec == std::errc::result_out_of_range) return OutOfRange<T>(text);
    }
    double d;
    if (!ParseDouble(text, &d)) {
      return FieldError(Quoted(text) + " is not an integer");
    }
    if (d != std::floor(d)) {
      return FieldError(std::string(text.substr(0, 40)) + " is not an integer (it has a fraction)");
    }
    // 2^63 and 2^64 are exact doubles; anything at or past them is out of an int64's/uint64's range.
    if (d < static_cast<double>(std::numeric_limits<T>::min()) ||
        d >= std::ldexp(1.0, std::numeric_limits<T>::digits)) {
      return OutOfRange<T>(text);
    }
    *value = static_cast<T>(d);
    return Status::Ok();
  }
  template <typename T>
  Status OutOfRange(std::string_view text) {
    return FieldError(std::string(text.substr(0, 40)) + " is out of range [" +
                      std::to_string(std::numeric_limits<T>::min()) + ", " +
                      std::to_string(std::numeric_limits<T>::max()) + "]");
  }

  // The text of a number: a number token, or the contents of a string (proto3 JSON takes both).
  Status ReadNumberText(const FieldDescriptor* field, std::string_view* text, bool* quoted) {
    char c = 0;
    Peek(&c);
    if (c == '"') {
      FABLOC_RETURN_IF_ERROR(ReadString(&scratch_));
      *text = scratch_;
      *quoted = true;
      return Status::Ok();
    }
    if (c != '-' && (c < '0' || c > '9')) {
      return FieldError(std::string("expected a number (") + field->cpp_type_name() + "), got " +
                        TypeName(c));
    }
    bool integral;
    *quoted = false;
    return ReadNumberToken(text, &integral);
  }

  Status ReadFloating(const FieldDescriptor* field, double* value) {
    std::string_view text;
    bool quoted;
    FABLOC_RETURN_IF_ERROR(ReadNumberText(field, &text, &quoted));
    if (quoted) {
      if (text == "NaN") {
        *value = std::numeric_limits<double>::quiet_NaN();
        return Status::Ok();
      }
      if (text == "Infinity" || text == "-Infinity") {
        *value = text[0] == '-' ? -HUGE_VAL : HUGE_VAL;
        return Status::Ok();
      }
    }
    if (!ParseDouble(text, value)) {
      return FieldError(Quoted(text) +
                        " is not a number a double can hold (or \"NaN\", \"Infinity\", "
                        "\"-Infinity\")");
    }
    if (field->cpp_type() == FieldDescriptor::CPPTYPE_FLOAT &&
        std::fabs(*value) > std::numeric_limits<float>::max()) {
      return FieldError(std::string(text.substr(0, 40)) + " is out of a float's range");
    }
    return Status::Ok();
  }

  Status ReadEnum(const FieldDescriptor* field, int* value) {
    char c = 0;
    Peek(&c);
    if (c == '"') {
      FABLOC_RETURN_IF_ERROR(ReadString(&scratch_));
      const EnumValueDescriptor* v = field->enum_type()->FindValueByName(scratch_);
      if (v == nullptr) {
        return FieldError(Quoted(scratch_) + " is not a value of " + field->enum_type()->name());
      }
      *value = v->number();
      return Status::Ok();
    }
    std::string_view text;
    bool quoted;
    FABLOC_RETURN_IF_ERROR(ReadNumberText(field, &text, &quoted));
    int32_t number = 0;
    FABLOC_RETURN_IF_ERROR(ParseInteger(text, &number));
    *value = number;
    return Status::Ok();
  }

  Status ReadBase64(std::string* out) {
    FABLOC_RETURN_IF_ERROR(ReadString(&scratch_));
    out->clear();
    uint32_t bits = 0;
    int count = 0;
    size_t padding = 0;
    for (char c : scratch_) {
      int v;
      if (c >= 'A' && c <= 'Z') {
        v = c - 'A';
      } else if (c >= 'a' && c <= 'z') {
        v = c - 'a' + 26;
      } else if (c >= '0' && c <= '9') {
        v = c - '0' + 52;
      } else if (c == '+' || c == '-') {
        v = 62;
      } else if (c == '/' || c == '_') {
        v = 63;
      } else if (c == '=') {
        ++padding;
        continue;
      } else {
        return FieldError("not base64 (a character outside its alphabet)");
      }
      if (padding > 0) return FieldError("not base64 (data after '=')");
      bits = (bits << 6) | static_cast<uint32_t>(v);
      if (++count == 4) {
        out->push_back(static_cast<char>(bits >> 16));
        out->push_back(static_cast<char>(bits >> 8));
        out->push_back(static_cast<char>(bits));
        bits = 0;
        count = 0;
      }
    }
    if (count == 1 || padding > 2) return FieldError("not base64 (wrong length)");
    if (count == 2) out->push_back(static_cast<char>(bits >> 4));
    if (count == 3) {
      out->push_back(static_cast<char>(bits >> 10));
      out->push_back(static_cast<char>(bits >> 2));
    }
    return Status::Ok();
  }

  // ---- values into fields ----
  Status ReadMessage(Message* message, int depth) {
    if (depth >= kMaxDepth) return Syntax("nested deeper than " + std::to_string(kMaxDepth));
    const Descriptor* descriptor = message->GetDescriptor();
    if (IsWellKnownType(descriptor)) {
      return FieldError(descriptor->full_name() + " is not supported in this API's JSON");
    }
    FABLOC_RETURN_IF_ERROR(Expect('{'));
    const int field_count = descriptor->field_count();
    uint64_t seen_small = 0;
    std::vector<bool> seen_large(field_count > 64 ? field_count : 0);
    char c;
    if (!Peek(&c)) return Syntax("unterminated object");
    if (c == '}') {
      ++pos_;
      return Status::Ok();
    }
    for (;;) {
      if (!Peek(&c) || c != '"') return Syntax("expected a field name in double quotes");
      FABLOC_RETURN_IF_ERROR(ReadString(&key_));
      const FieldDescriptor* field = FieldNamed(descriptor, key_);
      if (field == nullptr) {
        std::string where = path_.empty() ? descriptor->name() : Path();
        return Status::InvalidArgument(std::string(what_) + ": unknown field " + Quoted(key_) +
                                       " in " + where);
      }
      const int index = field->index();
      const bool repeated_key =
          field_count > 64 ? seen_large[index] : ((seen_small >> index) & 1) != 0;
      path_.push_back({field, -1});
      if (repeated_key) return FieldError("given twice (by its proto and its JSON name?)");
      if (field_count > 64) {
        seen_large[index] = true;
      } else {
        seen_small |= uint64_t{1} << index;
      }
      FABLOC_RETURN_IF_ERROR(Expect(':'));
      FABLOC_RETURN_IF_ERROR(ReadField(message, field, depth));
      path_.pop_back();
      if (!Peek(&c)) return Syntax("unterminated object");
      ++pos_;
      if (c == '}') return Status::Ok();
      if (c != ',') {
        --pos_;
        return Syntax("expected ',' or '}' after a field");
      }
    }
  }

  Status ReadField(Message* message, const FieldDescriptor* field, int depth) {
    const Reflection* reflection = message->GetReflection();
    char c;
    if (!Peek(&c)) return Syntax("expected a value, got the end of the input");
    if (c == 'n') {
      if (!Literal("null")) return Syntax("expected a value");
      reflection->ClearField(message, field);
      return Status::Ok();
    }
    if (field->is_map()) return FieldError("map fields are not supported in this API's JSON");
    if (!field->is_repeated()) return ReadValue(message, field, depth, false);
    if (c != '[') return FieldError(std::string("expected a list, got ") + TypeName(c));
    ++pos_;
    if (!Peek(&c)) return Syntax("unterminated list");
    if (c == ']') {
      ++pos_;
      return Status::Ok();
    }
    for (int i = 0;; ++i) {
      path_.back().index = i;
      if (!Peek(&c)) return Syntax("unterminated list");
      if (c == 'n') return FieldError("null is not allowed in a list");
      FABLOC_RETURN_IF_ERROR(ReadValue(message, field, depth, true));
      if (!Peek(&c)) return Syntax("unterminated list");
      ++pos_;
      if (c == ']') break;
      if (c != ',') {
        --pos_;
        return Syntax("expected ',' or ']' in a list");
      }
    }
    path_.back().index = -1;
    return Status::Ok();
  }

  Status ReadValue(Message* message, const FieldDescriptor* field, int depth, bool add) {
    const Reflection* r = message->GetReflection();
    char c = 0;
    Peek(&c);
    switch (field->cpp_type()) {
      case FieldDescriptor::CPPTYPE_MESSAGE: {
        if (c != '{') return FieldError(std::string("expected an object, got ") + TypeName(c));
        Message* child = add ? r->AddMessage(message, field) : r->MutableMessage(message, field);
        return ReadMessage(child, depth + 1);
      }
      case FieldDescriptor::CPPTYPE_STRING: {
        if (c != '"') return FieldError(std::string("expected a string, got ") + TypeName(c));
        std::string value;
        FABLOC_RETURN_IF_ERROR(field->type() == FieldDescriptor::TYPE_BYTES ? ReadBase64(&value)
                                                                            : ReadString(&value));
        add ? r->AddString(message, field, std::move(value))
            : r->SetString(message, field, std::move(value));
        return Status::Ok();
      }
      case FieldDescriptor::CPPTYPE_BOOL: {
        bool value;
        if (Literal("true")) {
          value = true;
        } else if (Literal("false")) {
          value = false;
        } else {
          return FieldError(std::string("expected true or false, got ") + TypeName(c));
        }
        add ? r->AddBool(message, field, value) : r->SetBool(message, field, value);
        return Status::Ok();
      }
      case FieldDescriptor::CPPTYPE_DOUBLE:
      case FieldDescriptor::CPPTYPE_FLOAT: {
        double value = 0;
        FABLOC_RETURN_IF_ERROR(ReadFloating(field, &value));
        if (field->cpp_type() == FieldDescriptor::CPPTYPE_DOUBLE) {
          add ? r->AddDouble(message, field, value) : r->SetDouble(message, field, value);
        } else {
          const float f = static_cast<float>(value);
          add ? r->AddFloat(message, field, f) : r->SetFloat(message, field, f);
        }
        return Status::Ok();
      }
      case FieldDescriptor::CPPTYPE_ENUM: {
        int value = 0;
        FABLOC_RETURN_IF_ERROR(ReadEnum(field, &value));
        add ? r->AddEnumValue(message, field, value) : r->SetEnumValue(message, field, value);
        return Status::Ok();
      }
      default: break;
    }
    std::string_view text;
    bool quoted;
    FABLOC_RETURN_IF_ERROR(ReadNumberText(field, &text, &quoted));
    switch (field->cpp_type()) {
      case FieldDescriptor::CPPTYPE_INT32:
        return StoreInteger<int32_t>(text, message, field, add, &Reflection::AddInt32, &Reflection::SetInt32);
      case FieldDescriptor::CPPTYPE_INT64:
        return StoreInteger<int64_t>(text, message, field, add, &Reflection::AddInt64, &Reflection::SetInt64);
      case FieldDescriptor::CPPTYPE_UINT32:
        return StoreInteger<uint32_t>(text, message, field, add, &Reflection::AddUInt32, &Reflection::SetUInt32);
      case FieldDescriptor::CPPTYPE_UINT64:
        return StoreInteger<uint64_t>(text, message, field, add, &Reflection::AddUInt64, &Reflection::SetUInt64);
      default: return FieldError("unsupported field type");
    }
  }

  // Parses `text` as a T and appends it to a repeated `field` (`add`) or sets it.
  template <typename T>
  Status StoreInteger(std::string_view text, Message* message, const FieldDescriptor* field, bool add,
                      void (Reflection::*add_value)(Message*, const FieldDescriptor*, T) const,
                      void (Reflection::*set_value)(Message*, const FieldDescriptor*, T) const) {
    T v = 0;
    FABLOC_RETURN_IF_ERROR(ParseInteger(text, &v));
    (message->GetReflection()->*(add ? add_value : set_value))(message, field, v);
    return Status::Ok();
  }

  const std::string_view s_;
  const std::string_view what_;
  size_t pos_ = 0;
  std::vector<PathStep> path_;
  std::string key_;      // the field name being looked up
  std::string scratch_;  // a quoted number, enum name or base64 text
};

// ---- writing ----

void AppendQuoted(std::string_view s, std::string* out) {
  static constexpr char kHex[] = "0123456789abcdef";
  out->push_back('"');
  size_t i = 0;
  while (i < s.size()) {
    const size_t start = i;
    while (i < s.size()) {
      const unsigned char c = static_cast<unsigned char>(s[i]);
      if (c < 0x20 || c == '"' || c == '\\' || c >= 0x80) break;
      ++i;
    }
    out->append(s.data() + start, i - start);
    if (i == s.size()) break;
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x80) {
      // Copy a valid UTF-8 sequence; an invalid byte becomes U+FFFD, so the output stays valid.
      size_t length = c >= 0xf0 ? 4 : c >= 0xe0 ? 3 : c >= 0xc2 ? 2 : 0;
      if (c > 0xf4 || i + length > s.size()) length = 0;
      for (size_t k = 1; k < length; ++k) {
        if ((static_cast<unsigned char>(s[i + k]) & 0xc0) != 0x80) length = 0;
      }
      if (length == 0) {
        out->append("\\ufffd");
        ++i;
      } else {
        out->append(s.data() + i, length);
        i += length;
      }
      continue;
    }
    ++i;
    switch (c) {
      case '"': out->append("\\\""); break;
      case '\\': out->append("\\\\"); break;
      case '\n': out->append("\\n"); break;
      case '\r': out->append("\\r"); break;
      case '\t': out->append("\\t"); break;
      case '\b': out->append("\\b"); break;
      case '\f': out->append("\\f"); break;
      default:
        out->append("\\u00");
        out->push_back(kHex[c >> 4]);
        out->push_back(kHex[c & 0xf]);
    }
  }
  out->push_back('"');
}

template <typename T>
void AppendNumber(T value, std::string* out) {
  char buf[32];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, value);
  out->append(buf, ec == std::errc() ? end : buf);
}

template <typename T>
void AppendFloating(T value, std::string* out) {
  if (std::isnan(value)) {
    out->append("\"NaN\"");
  } else if (std::isinf(value)) {
    out->append(value > 0 ? "\"Infinity\"" : "\"-Infinity\"");
  } else {
    AppendNumber(value, out);  // the shortest text that reads back as the same value
  }
}

void AppendBase64(std::string_view bytes, std::string* out) {
  out->push_back('"');
  size_t i = 0;
  for (; i + 3 <= bytes.size(); i += 3) {
    const uint32_t v = (static_cast<uint8_t>(bytes[i]) << 16) |
                       (static_cast<uint8_t>(bytes[i + 1]) << 8) | static_cast<uint8_t>(bytes[i + 2]);
    out->push_back(kBase64[v >> 18]);
    out->push_back(kBase64[(v >> 12) & 63]);
    out->push_back(kBase64[(v >> 6) & 63]);
    out->push_back(kBase64[v & 63]);
  }
  if (const size_t rest = bytes.size() - i; rest > 0) {
    uint32_t v = static_cast<uint8_t>(bytes[i]) << 16;
    if (rest == 2) v |= static_cast<uint8_t>(bytes[i + 1]) << 8;
    out->push_back(kBase64[v >> 18]);
    out->push_back(kBase64[(v >> 12) & 63]);
    out->push_back(rest == 2 ? kBase64[(v >> 6) & 63] : '=');
    out->push_back('=');
  }
  out->push_back('"');
}

void AppendMessage(const Message& message, std::string* out);

// One value of `field` (element `index` when repeated).
void AppendValue(const Message& m, const FieldDescriptor* field, int index, std::string* out) {
  const Reflection* r = m.GetReflection();
  const bool rep = index >= 0;
  switch (field->cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
      AppendNumber(rep ? r->GetRepeatedInt32(m, field, index) : r->GetInt32(m, field), out);
      break;
    case FieldDescriptor::CPPTYPE_UINT32:
      AppendNumber(rep ? r->GetRepeatedUInt32(m, field, index) : r->GetUInt32(m, field), out);
      break;
    case FieldDescriptor::CPPTYPE_INT64:
      out->push_back('"');
      AppendNumber(rep ? r->GetRepeatedInt64(m, field, index) : r->GetInt64(m, field), out);
      out->push_back('"');
      break;
    case FieldDescriptor::CPPTYPE_UINT64:
      out->push_back('"');
      AppendNumber(rep ? r->GetRepeatedUInt64(m, field, index) : r->GetUInt64(m, field), out);
      out->push_back('"');
      break;
    case FieldDescriptor::CPPTYPE_DOUBLE:
      AppendFloating(rep ? r->GetRepeatedDouble(m, field, index) : r->GetDouble(m, field), out);
      break;
    case FieldDescriptor::CPPTYPE_FLOAT:
      AppendFloating(rep ? r->GetRepeatedFloat(m, field, index) : r->GetFloat(m, field), out);
      break;
    case FieldDescriptor::CPPTYPE_BOOL:
      out->append((rep ? r->GetRepeatedBool(m, field, index) : r->GetBool(m, field)) ? "true"
                                                                                       : "false");
      break;
    case FieldDescriptor::CPPTYPE_ENUM: {
      const int number = rep ? r->GetRepeatedEnumValue(m, field, index) : r->GetEnumValue(m, field);
      if (const EnumValueDescriptor* v = field->enum_type()->FindValueByNumber(number)) {
        AppendQuoted(v->name(), out);
      } else {
        AppendNumber(number, out);
      }
      break;
    }
    case FieldDescriptor::CPPTYPE_STRING: {
      std::string scratch;
      const std::string& value = rep ? r->GetRepeatedStringReference(m, field, index, &scratch)
                                     : r->GetStringReference(m, field, &scratch);
      if (field->type() == FieldDescriptor::TYPE_BYTES) {
        AppendBase64(value, out);
      } else {
        AppendQuoted(value, out);
      }
      break;
    }
    case FieldDescriptor::CPPTYPE_MESSAGE:
      AppendMessage(rep ? r->GetRepeatedMessage(m, field, index) : r->GetMessage(m, field), out);
      break;
  }
}

void AppendMessage(const Message& message, std::string* out) {
  const Descriptor* descriptor = message.GetDescriptor();
  const Reflection* r = message.GetReflection();
  out->push_back('{');
  bool first = true;
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const FieldDescriptor* field = descriptor->field(i);
    if (!field->is_repeated() && field->has_presence() && !r->HasField(message, field)) continue;
    if (!first) out->push_back(',');
    first = false;
    out->push_back('"');
    out->append(field->json_name());
    out->append("\":");
    if (!field->is_repeated()) {
      AppendValue(message, field, -1, out);
      continue;
    }
    out->push_back('[');
    const int n = r->FieldSize(message, field);
    for (int k = 0; k < n; ++k) {
      if (k > 0) out->push_back(',');
      AppendValue(message, field, k, out);
    }
    out->push_back(']');
  }
  out->push_back('}');
}

}  // namespace

Status ParseProtoJson(std::string_view json, std::string_view what,
                      google::protobuf::Message* message) {
  return Reader(json, what).ReadDocument(message);
}

void AppendProtoJson(const google::protobuf::Message& message, std::string* out) {
  AppendMessage(message, out);
}

}  // namespace fabloc::server
