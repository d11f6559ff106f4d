#include "calib/json_input.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>

namespace raycal {
namespace {

// Reads `text` (one JSON value) as an integer from 1 to 65536; the error otherwise.
std::string ReadInteger(const std::string& text, int64_t* out) {
  std::string error;
  JsonInput input("model file 'm.json'", &error);
  JsonInput::json root;
  if (!input.Parse(R"({"image_width": )" + text + "}", &root)) return error;
  if (!input.Integer(root, "", "image_width", 1, 65536, out)) return error;
  return "";
}

TEST(JsonInput, AnIntegerMayBeWrittenAsAnIntegralNumber) {
  for (const char* text : {"640", "640.0", "6.4e2", "640.000", "64000e-2"}) {
    int64_t value = 0;
    EXPECT_EQ(ReadInteger(text, &value), "") << text;
    EXPECT_EQ(value, 640) << text;
  }
}

TEST(JsonInput, ANumberWithAFractionOrOutOfRangeIsRefusedNamingTheField) {
  int64_t value = 0;
  EXPECT_EQ(ReadInteger("640.5", &value),
            "model file 'm.json': image_width is 640.5, expected an integer from 1 to 65536");
  EXPECT_EQ(ReadInteger("65537.0", &value),
            "model file 'm.json': image_width is 65537.0, expected an integer from 1 to 65536");
  EXPECT_EQ(ReadInteger("0.0", &value),
            "model file 'm.json': image_width is 0.0, expected an integer from 1 to 65536");
  EXPECT_EQ(ReadInteger("1e300", &value),
            "model file 'm.json': image_width is 1e+300, expected an integer from 1 to 65536");
  EXPECT_EQ(ReadInteger("\"640\"", &value),
            "model file 'm.json': image_width is \"640\", expected an integer from 1 to 65536");
  // Beyond 2^53 a double may not be the integer written.
  std::string error;
  JsonInput input("", &error);
  JsonInput::json root;
  ASSERT_TRUE(input.Parse(R"({"t": 9007199254740994.0, "u": 9007199254740992.0})", &root));
  EXPECT_FALSE(input.Integer(root, "", "t", INT64_MIN, INT64_MAX, &value));
  EXPECT_NE(error.find("t is 9.007199254740994e+15, expected an integer"), std::string::npos)
      << error;
  ASSERT_TRUE(input.Integer(root, "", "u", INT64_MIN, INT64_MAX, &value)) << error;
  EXPECT_EQ(value, int64_t{1} << 53);
}

}  // namespace
}  // namespace raycal
