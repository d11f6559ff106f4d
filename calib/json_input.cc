#include "calib/json_input.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <utility>
#include <vector>

namespace raycal {
namespace {

using nlohmann::json;

// Follows a SAX parse to know the path of the value being read when the parse fails.
class PathTracker : public nlohmann::json_sax<json> {
 public:
  bool null() override { return Value(); }
  bool boolean(bool) override { return Value(); }
  bool number_integer(number_integer_t) override { return Value(); }
  bool number_unsigned(number_unsigned_t) override { return Value(); }
  bool number_float(number_float_t, const string_t&) override { return Value(); }
  bool string(string_t&) override { return Value(); }
  bool binary(binary_t&) override { return Value(); }
  bool start_object(std::size_t) override { return Open(false); }
  bool key(string_t& key) override {
    frames_.back().key = key;
    return true;
  }
  bool end_object() override { return Close(); }
  bool start_array(std::size_t) override { return Open(true); }
  bool end_array() override { return Close(); }
  bool parse_error(std::size_t position, const std::string& token,
                   const nlohmann::detail::exception& e) override {
    position_ = position;
    token_ = token;
    id_ = e.id;
    return false;
  }

  std::string CurrentPath() const {
    std::string path;
    for (const Frame& frame : frames_)
      path = frame.array ? JsonInput::Path(path, frame.index) : JsonInput::Path(path, frame.key);
    return path;
  }
  size_t position() const { return position_; }
  const std::string& token() const { return token_; }
  int id() const { return id_; }

 private:
  struct Frame {
    bool array = false;
    size_t index = 0;
    std::string key;
  };
  bool Value() {
    if (!frames_.empty() && frames_.back().array) ++frames_.back().index;
    return true;
  }
  bool Open(bool array) {
    frames_.push_back({array, 0, ""});
    return true;
  }
  bool Close() {
    frames_.pop_back();
    return Value();
  }

  std::vector<Frame> frames_;
  size_t position_ = 0;
  std::string token_;
  int id_ = 0;
};

std::string Quote(std::string text, size_t limit) {
  if (text.size() > limit) text = text.substr(0, limit) + "...";
  return text;
}

}  // namespace

JsonInput::JsonInput(std::string document, std::string* error)
    : document_(std::move(document)), error_(error) {}

bool JsonInput::Fail(const std::string& field, const std::string& problem) {
  *error_ = document_.empty() ? field + " " + problem : document_ + ": " + field + " " + problem;
  return false;
}

std::string JsonInput::Path(const std::string& where, const std::string& key) {
  const bool plain = !key.empty() && !std::isdigit(static_cast<unsigned char>(key[0])) &&
                     std::all_of(key.begin(), key.end(), [](char c) {
                       return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
                     });
  if (!plain) return where + "[" + nlohmann::json(key).dump() + "]";
  return where.empty() ? key : where + "." + key;
}

std::string JsonInput::Path(const std::string& where, size_t index) {
  return where + "[" + std::to_string(index) + "]";
}

std::string JsonInput::Show(const json& value) {
  if (value.is_object()) return "an object";
  if (value.is_array()) return "an array";
  return Quote(value.dump(), 40);
}

bool JsonInput::Parse(const std::string& text, json* root) {
  json parsed = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!parsed.is_discarded()) {
    *root = std::move(parsed);
    return true;
  }
  PathTracker tracker;
  json::sax_parse(text, &tracker);
  const std::string field = tracker.CurrentPath();
  const std::string token = Quote(tracker.token(), 40);
  if (tracker.id() == 406) {  // out_of_range: a number beyond the range of a double
    return Fail(field.empty() ? "the document" : field,
                "is " + token + ", a number out of range (a double holds at most about 1.8e308)");
  }
  // The position counts the bytes read, the failing one included.
  const size_t byte = tracker.position() == 0 ? 0 : tracker.position() - 1;
  size_t line = 1, column = 1;
  for (size_t i = 0; i < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  std::string where = "at line " + std::to_string(line) + ", column " + std::to_string(column);
  if (!field.empty()) where += " (in " + field + ")";
  const std::string subject = document_.empty() ? std::string("the text") : document_;
  *error_ = byte >= text.size()
                ? subject + " ends too early (truncated?) " + where
                : subject + " is not JSON: a syntax error " + where + ", near '" + token + "'";
  return false;
}

bool JsonInput::Member(const json& object, const std::string& where, const char* key,
                       const json** value) {
  if (!object.is_object()) {
    return Fail(where.empty() ? "the document" : where,
                "is " + Show(object) + ", expected an object");
  }
  const auto it = object.find(key);
  if (it == object.end()) return Fail(Path(where, key), "is missing");
  *value = &*it;
  return true;
}

bool JsonInput::ToString(const json& value, const std::string& field, std::string* out) {
  if (!value.is_string()) return Fail(field, "is " + Show(value) + ", expected a string");
  *out = value.get<std::string>();
  return true;
}

bool JsonInput::ToBool(const json& value, const std::string& field, bool* out) {
  if (!value.is_boolean()) return Fail(field, "is " + Show(value) + ", expected true or false");
  *out = value.get<bool>();
  return true;
}

bool JsonInput::ToInteger(const json& value, const std::string& field, int64_t min, int64_t max,
                          int64_t* out) {
  const std::string expected =
      "expected an integer from " + std::to_string(min) + " to " + std::to_string(max);
  if (value.is_number_float()) {
    // An integral double (640.0, 6.4e2), as writers that keep every number a double spell
    // integers, is that integer; one beyond 2^53 may not be the integer written, and is refused.
    const double number = value.get<double>();
    constexpr double kExact = 9007199254740992.0;  // 2^53
    if (!(std::trunc(number) == number && std::abs(number) <= kExact))
      return Fail(field, "is " + Show(value) + ", " + expected);
    *out = static_cast<int64_t>(number);
  } else if (!value.is_number_integer()) {
    return Fail(field, "is " + Show(value) + ", " + expected);
  } else if (value.is_number_unsigned()) {
    const uint64_t wide = value.get<uint64_t>();
    if (max < 0 || wide > static_cast<uint64_t>(max))
      return Fail(field, "is " + Show(value) + ", " + expected);
    *out = static_cast<int64_t>(wide);
  } else {
    *out = value.get<int64_t>();
  }
  if (*out < min || *out > max) return Fail(field, "is " + Show(value) + ", " + expected);
  return true;
}

bool JsonInput::ToInt(const json& value, const std::string& field, int min, int max, int* out) {
  int64_t wide = 0;
  if (!ToInteger(value, field, min, max, &wide)) return false;
  *out = static_cast<int>(wide);
  return true;
}

bool JsonInput::ToNumber(const json& value, const std::string& field, double* out) {
  if (!value.is_number()) return Fail(field, "is " + Show(value) + ", expected a number");
  const double number = value.get<double>();
  if (!std::isfinite(number))
    return Fail(field, "is " + Show(value) + ", expected a finite number");
  *out = number;
  return true;
}

bool JsonInput::ToNumberOrNull(const json& value, const std::string& field, double* out) {
  if (value.is_null()) {
    *out = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (!value.is_number()) return Fail(field, "is " + Show(value) + ", expected a number or null");
  return ToNumber(value, field, out);
}

bool JsonInput::String(const json& object, const std::string& where, const char* key,
                       std::string* out) {
  const json* value;
  return Member(object, where, key, &value) && ToString(*value, Path(where, key), out);
}

bool JsonInput::Integer(const json& object, const std::string& where, const char* key, int64_t min,
                        int64_t max, int64_t* out) {
  const json* value;
  return Member(object, where, key, &value) && ToInteger(*value, Path(where, key), min, max, out);
}

bool JsonInput::Int(const json& object, const std::string& where, const char* key, int min, int max,
                    int* out) {
  const json* value;
  return Member(object, where, key, &value) && ToInt(*value, Path(where, key), min, max, out);
}

bool JsonInput::Number(const json& object, const std::string& where, const char* key, double* out) {
  const json* value;
  return Member(object, where, key, &value) && ToNumber(*value, Path(where, key), out);
}

bool JsonInput::NumberOrNull(const json& object, const std::string& where, const char* key,
                             double* out) {
  const json* value;
  return Member(object, where, key, &value) && ToNumberOrNull(*value, Path(where, key), out);
}

}  // namespace raycal
