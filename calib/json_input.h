// Reading the JSON files a user gives raycal (captured-set manifests, model files, detection
// corrections). Every error is one sentence naming the document and the field by its path, and
// for a wrong type or value what was expected, e.g.
//   captured set manifest 'demo/session.json': source.exposure_us is 1e999, a number out of range
//   model file 'm.json': image_width is "640", expected an integer from 1 to 100000
// No nlohmann exception escapes: the parse and every read are checked.
#ifndef RAYCAL_CALIB_JSON_INPUT_H_
#define RAYCAL_CALIB_JSON_INPUT_H_

#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

namespace raycal {

class JsonInput {
 public:
  using json = nlohmann::json;

  // `document` names the input at the start of every error, e.g. "model file 'm.json'"; when
  // empty, errors start with the field. Errors go to *error.
  JsonInput(std::string document, std::string* error);

  // Parses `text`. A syntax error is reported with its line, column and the field being read; a
  // number out of the range of a double (1e999) with its field.
  [[nodiscard]] bool Parse(const std::string& text, json* root);

  // Sets *error to "DOCUMENT: FIELD PROBLEM" and returns false.
  bool Fail(const std::string& field, const std::string& problem);

  // Field paths: Path("source", "width") is "source.width", Path("", "frames") is "frames",
  // Path("frames", 3) is "frames[3]"; a key that is not a name is quoted: Path("images",
  // "a.png") is 'images["a.png"]'.
  static std::string Path(const std::string& where, const std::string& key);
  static std::string Path(const std::string& where, size_t index);
  // A short spelling of `value` for errors (at most about 40 characters).
  static std::string Show(const json& value);

  // The member `key` of `object` (the value at path `where`); "WHERE.KEY is missing" otherwise.
  [[nodiscard]] bool Member(const json& object, const std::string& where, const char* key,
                            const json** value);

  // Checked conversions of a value at path `field`. An integer may be written as an integral
  // number with a fraction or an exponent (640.0 or 6.4e2 is 640, up to 2^53 in magnitude); 640.5
  // is refused, naming the field: "image_width is 640.5, expected an integer from 1 to 65536".
  [[nodiscard]] bool ToString(const json& value, const std::string& field, std::string* out);
  [[nodiscard]] bool ToBool(const json& value, const std::string& field, bool* out);
  [[nodiscard]] bool ToInteger(const json& value, const std::string& field, int64_t min,
                               int64_t max, int64_t* out);
  [[nodiscard]] bool ToInt(const json& value, const std::string& field, int min, int max, int* out);
  // A finite number (an integer or not).
  [[nodiscard]] bool ToNumber(const json& value, const std::string& field, double* out);
  // A finite number, or null read as NaN.
  [[nodiscard]] bool ToNumberOrNull(const json& value, const std::string& field, double* out);

  // Member() followed by the conversion.
  [[nodiscard]] bool String(const json& object, const std::string& where, const char* key,
                            std::string* out);
  [[nodiscard]] bool Integer(const json& object, const std::string& where, const char* key,
                             int64_t min, int64_t max, int64_t* out);
  [[nodiscard]] bool Int(const json& object, const std::string& where, const char* key, int min,
                         int max, int* out);
  [[nodiscard]] bool Number(const json& object, const std::string& where, const char* key,
                            double* out);
  [[nodiscard]] bool NumberOrNull(const json& object, const std::string& where, const char* key,
                                  double* out);

 private:
  std::string document_;
  std::string* error_;
};

}  // namespace raycal

#endif  // RAYCAL_CALIB_JSON_INPUT_H_
