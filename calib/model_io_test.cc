#include "calib/model_io.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <tuple>
#include <vector>

#include "calib/atomic_file.h"

namespace raycal {
namespace {

GenericCamera SmallCamera() {
  GenericCamera camera;
  camera.width = 64;
  camera.height = 48;
  camera.directions = PixelSpline::Layout(64, 48, 16.0);
  std::vector<DirectionObservation> obs;
  for (double v = 0; v < 48; v += 3) {
    for (double u = 0; u < 64; u += 3) {
      obs.push_back(
          {{u, v}, Eigen::Vector3d((u - 31.5) / 50.0, (v - 23.5) / 50.0, 1.0).normalized()});
    }
  }
  std::string error;
  EXPECT_TRUE(FitDirectionSpline(obs, 1e-3, 0.0, &camera.directions, &error)) << error;
  camera.curvature_penalty = 1e-3;
  camera.mask.cell_px = 8;
  camera.mask.cols = 8;
  camera.mask.rows = 6;
  camera.mask.cells.assign(48, 1);
  camera.mask.cells[0] = 0;
  for (int i = 0; i < 48; ++i) {
    RaySample s;
    s.pixel = {(i % 8) * 8 + 3.5, (i / 8) * 8 + 3.5};
    camera.Unproject(s.pixel, &s.ray);
    s.num_points = 2;
    if (camera.mask.cells[i]) camera.samples.push_back(s);
  }
  return camera;
}

std::string TempPath(const std::string& name) {
  const std::string dir = testing::TempDir() + "raycal_model_io_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  return dir + "/" + name;
}

TEST(ModelIoTest, RoundTripKeepsTheCamera) {
  const GenericCamera camera = SmallCamera();
  CalibrationStatistics stats;
  stats.num_images = 3;
  stats.images.push_back({"0000.png", "used", "", 54, 1e-4, 1e-4, 0.2, 0});
  ModelProvenance provenance{"some/set", "checkerboard:9x6:0.03", {"0000.png"}, "test"};
  const std::string path = TempPath("model.json");
  std::string error;
  ASSERT_TRUE(WriteModel(path, camera, stats, provenance, &error)) << error;
  GenericCamera read;
  ModelProvenance read_provenance;
  ASSERT_TRUE(ReadModel(path, &read, &read_provenance, &error)) << error;
  EXPECT_EQ(read.width, 64);
  EXPECT_EQ(read.kind, CameraKind::kCentral);
  EXPECT_EQ(read.samples.size(), camera.samples.size());
  EXPECT_EQ(read.mask.cells, camera.mask.cells);
  EXPECT_EQ(read_provenance.board_spec, "checkerboard:9x6:0.03");
  for (double u : {5.0, 20.5, 63.0}) {
    Ray a, b;
    ASSERT_EQ(camera.Unproject({u, 30.0}, &a), read.Unproject({u, 30.0}, &b));
    EXPECT_LT((a.direction - b.direction).norm(), 1e-15);
  }
}

// A parametric base (calib/generic_camera.h, DirectionBase) is written and read back: the same
// rays inside and beyond the calibrated region.
TEST(ModelIoTest, RoundTripKeepsTheBase) {
  GenericCamera camera = SmallCamera();
  auto base = std::make_shared<DirectionBase>();
  base->camera.family = AnchorFamily::kKannalaBrandt;
  base->camera.params = {40.0, 41.0, 31.5, 23.5, 0.01, -0.002, 0.0, 0.0, 0.0};
  base->spline_from_camera =
      Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.0, 1.0, 1.0).normalized()).toRotationMatrix();
  base->lifting_xi = 2.0;
  camera.directions.base = base;
  const std::string path = TempPath("based.json");
  std::string error;
  ASSERT_TRUE(WriteModel(path, camera, CalibrationStatistics{}, ModelProvenance{}, &error))
      << error;
  GenericCamera read;
  ASSERT_TRUE(ReadModel(path, &read, nullptr, &error)) << error;
  ASSERT_TRUE(read.Extends());
  EXPECT_EQ(read.directions.base->camera.family, AnchorFamily::kKannalaBrandt);
  for (const Eigen::Vector2d& pixel : {Eigen::Vector2d(2.0, 2.0), Eigen::Vector2d(40.0, 30.0)}) {
    Ray a, b;
    ASSERT_TRUE(camera.Unproject(pixel, &a, Reach::kExtended));
    ASSERT_TRUE(read.Unproject(pixel, &b, Reach::kExtended));
    EXPECT_LT((a.direction - b.direction).norm(), 1e-12) << pixel.transpose();
  }
  // A base that is not one is refused with its field.
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const auto& [from, to, field] :
       std::vector<std::tuple<std::string, std::string, std::string>>{
           {"\"kannala-brandt\"", "\"fisheye\"", "interpolant.base.family"},
           {"\"lifting_xi\": 2.0", "\"lifting_xi\": -1.0", "interpolant.base.lifting_xi"}}) {
    std::string bad = text;
    const size_t at = bad.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    bad.replace(at, from.size(), to);
    const std::string bad_path = TempPath("bad_base.json");
    std::ofstream(bad_path) << bad;
    EXPECT_FALSE(ReadModel(bad_path, &read, nullptr, &error));
    EXPECT_NE(error.find(field), std::string::npos) << error;
  }
}

TEST(ModelIoTest, BadFilesAreExplained) {
  std::string error;
  GenericCamera camera;
  EXPECT_FALSE(ReadModel(TempPath("missing.json"), &camera, nullptr, &error));
  const std::string path = TempPath("bad.json");
  ASSERT_TRUE(WriteFileAtomically(path, "{ not json", &error));
  EXPECT_FALSE(ReadModel(path, &camera, nullptr, &error));
  EXPECT_NE(error.find("not JSON"), std::string::npos) << error;
  ASSERT_TRUE(WriteFileAtomically(path, R"({"format": "raycal-model", "version": 99})", &error));
  EXPECT_FALSE(ReadModel(path, &camera, nullptr, &error));
  EXPECT_NE(error.find("version"), std::string::npos) << error;
  std::string text = ModelToJson(SmallCamera(), {}, {});
  text.replace(text.find("\"image_width\": 64"), 17, "\"image_width\": 640");
  ASSERT_TRUE(WriteFileAtomically(path, text, &error));
  EXPECT_FALSE(ReadModel(path, &camera, nullptr, &error));
  EXPECT_NE(error.find("image size"), std::string::npos) << error;
}

// Replaces the first `from` of the model text by `to`, reads it back and returns the error.
std::string ReadErrorWith(const std::string& from, const std::string& to) {
  std::string text =
      ModelToJson(SmallCamera(), {}, {"set", "checkerboard:9x6:0.03", {"0000.png"}, "test"});
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  const std::string path = TempPath("typed.json");
  std::string error;
  EXPECT_TRUE(WriteFileAtomically(path, text, &error)) << error;
  GenericCamera camera;
  ModelProvenance provenance;
  EXPECT_FALSE(ReadModel(path, &camera, &provenance, &error)) << "read " << to;
  return error;
}

TEST(ModelIoTest, FieldsOfTheWrongTypeOrRangeAreNamed) {
  const std::string path = TempPath("typed.json");
  EXPECT_EQ(ReadErrorWith("\"image_width\": 64", "\"image_width\": \"64\""),
            "model file " + path +
                " cannot be used: image_width is \"64\", expected an integer from 1 to 65536");
  EXPECT_EQ(ReadErrorWith("\"image_height\": 48", "\"image_height\": 4800000000"),
            "model file " + path +
                " cannot be used: image_height is 4800000000, expected an integer from 1 to 65536");
  EXPECT_EQ(ReadErrorWith("\"knot_spacing_px\": 16.0", "\"knot_spacing_px\": 1e999"),
            "model file " + path +
                " cannot be used: interpolant.knot_spacing_px is 1e999, a number out of range "
                "(a double holds at most about 1.8e308)");
  EXPECT_EQ(ReadErrorWith("\"kind\": \"central\"", "\"kind\": 3"),
            "model file " + path + " cannot be used: kind is 3, expected a string");
  EXPECT_EQ(
      ReadErrorWith("\"cell_px\": 8", "\"cell_px\": null"),
      "model file " + path +
          " cannot be used: validity_mask.cell_px is null, expected an integer from 1 to 65536");
  EXPECT_EQ(ReadErrorWith("\"raycal_version\": \"test\"", "\"raycal_version\": [1]"),
            "model file " + path +
                " cannot be used: calibrated_from.raycal_version is an array, expected a string");
  std::string error = ReadErrorWith("\"rows\": 47", "\"rows\": 46");
  EXPECT_NE(error.find("rays.data has 423 values, expected rows x cols = 414"), std::string::npos)
      << error;
  error = ReadErrorWith("\"rows\": 47", "\"rows\": -47");
  EXPECT_NE(error.find("rays.rows is -47, expected an integer from 0 to 2147483647"),
            std::string::npos)
      << error;
  // The first matrix of the text (keys are sorted) is interpolant.directions.
  error = ReadErrorWith("\"type_id\": \"opencv-matrix\"", "\"type_id\": \"matrix\"");
  EXPECT_NE(error.find("interpolant.directions.type_id is 'matrix', expected 'opencv-matrix'"),
            std::string::npos)
      << error;
  error = ReadErrorWith("\"data\": [\n", "\"data\": [\n\"x\",");
  EXPECT_NE(error.find("interpolant.directions.data has 127 values, expected rows x cols = 126"),
            std::string::npos)
      << error;
  nlohmann::json model = nlohmann::json::parse(ModelToJson(SmallCamera(), {}, {}));
  model["rays"]["data"][5] = "x";
  GenericCamera camera;
  EXPECT_FALSE(ModelFromJson(model.dump(), &camera, nullptr, &error));
  EXPECT_EQ(error, "rays.data[5] is \"x\", expected a number");
  model["rays"]["data"][5] = 0.5;
  model["rays"]["data"][8] = 2.5;
  EXPECT_FALSE(ModelFromJson(model.dump(), &camera, nullptr, &error));
  EXPECT_EQ(error, "rays.data[8] (num_points of ray 0) is 2.500000, expected a count");
  model["rays"]["data"][8] = 2;
  EXPECT_TRUE(ModelFromJson(model.dump(), &camera, nullptr, &error)) << error;
}

// A 64x48 map of 16-pixel cells: 4x3 cells, the region where std_deg < noise_deg (0.1).
RayUncertainty SmallUncertainty() {
  RayUncertainty u;
  u.cell_px = 16;
  u.cols = 4;
  u.rows = 3;
  u.noise_deg = 0.1;
  for (int i = 0; i < 12; ++i) {
    u.std_deg.push_back(0.02 * i);
    u.region.push_back(0.02 * i < 0.1);
  }
  return u;
}

TEST(ModelIoTest, RoundTripKeepsTheUncertainty) {
  GenericCamera camera = SmallCamera();
  camera.uncertainty = SmallUncertainty();
  GenericCamera read;
  std::string error;
  ASSERT_TRUE(ModelFromJson(ModelToJson(camera, {}, {}), &read, nullptr, &error)) << error;
  EXPECT_EQ(read.uncertainty.cell_px, 16);
  EXPECT_EQ(read.uncertainty.cols, 4);
  EXPECT_EQ(read.uncertainty.rows, 3);
  EXPECT_EQ(read.uncertainty.noise_deg, 0.1);
  EXPECT_EQ(read.uncertainty.std_deg, camera.uncertainty.std_deg);
  EXPECT_EQ(read.uncertainty.region, camera.uncertainty.region);
  // A model without one reads with an empty map.
  ASSERT_TRUE(ModelFromJson(ModelToJson(SmallCamera(), {}, {}), &read, nullptr, &error)) << error;
  EXPECT_TRUE(read.uncertainty.empty());
}

TEST(ModelIoTest, ABadUncertaintyMapIsNamed) {
  GenericCamera camera = SmallCamera();
  camera.uncertainty = SmallUncertainty();
  const nlohmann::json good = nlohmann::json::parse(ModelToJson(camera, {}, {}));
  auto error_with = [&](const std::function<void(nlohmann::json&)>& change) {
    nlohmann::json model = good;
    change(model["uncertainty"]);
    GenericCamera read;
    std::string error;
    EXPECT_FALSE(ModelFromJson(model.dump(), &read, nullptr, &error));
    return error;
  };
  EXPECT_EQ(error_with([](nlohmann::json& u) { u["std_deg"]["cols"] = 5; }),
            "uncertainty.std_deg.cols is 5, expected ceil(image_width / cell_px) = 4");
  EXPECT_EQ(error_with([](nlohmann::json& u) { u["cell_px"] = 0; }),
            "uncertainty.cell_px is 0, expected an integer from 1 to 65536");
  EXPECT_EQ(error_with([](nlohmann::json& u) { u["std_deg"]["data"][3] = -1.0; }),
            "uncertainty is inconsistent: the uncertainty map's value 3 is not a finite angle of "
            "0 degrees or more");
  EXPECT_EQ(error_with([](nlohmann::json& u) { u["region"]["data"][11] = 1; }),
            "uncertainty is inconsistent: the uncertainty region's cell 11 is not 0 or 1, or is 1 "
            "where the map is not below noise_deg");
  EXPECT_EQ(error_with([](nlohmann::json& u) { u["region"]["data"][0] = 2; }),
            "uncertainty.region has a cell that is not 0 or 1");
  EXPECT_EQ(error_with([](nlohmann::json& u) { u["noise_deg"] = "x"; }),
            "uncertainty.noise_deg is \"x\", expected a number");
  // The writer refuses an inconsistent map.
  camera.uncertainty.region[11] = 1;
  std::string error;
  EXPECT_FALSE(WriteModel(TempPath("bad_uncertainty.json"), camera, {}, {}, &error));
  EXPECT_NE(error.find("uncertainty region's cell 11"), std::string::npos) << error;
}

TEST(ModelIoTest, AModelThatIsNotARegularFileOrTooLargeIsRefusedUnread) {
  GenericCamera camera;
  std::string error;
  EXPECT_FALSE(ReadModel("/dev/zero", &camera, nullptr, &error));
  EXPECT_EQ(error,
            "cannot read '/dev/zero': it is a character device, not a regular file; give the path "
            "of a file");
  EXPECT_FALSE(ReadModel(testing::TempDir(), &camera, nullptr, &error));
  EXPECT_NE(error.find("it is a folder"), std::string::npos) << error;
  const std::string path = TempPath("huge.json");
  std::filesystem::remove(path);
  std::ofstream(path).close();
  std::filesystem::resize_file(path, kMaxModelFileBytes + 1);  // sparse: nothing is written
  EXPECT_FALSE(ReadModel(path, &camera, nullptr, &error));
  EXPECT_EQ(error, "cannot read '" + path +
                       "': it is 67108865 bytes, more than the 64 MiB raycal reads from one file");
  std::filesystem::remove(path);
}

TEST(ModelIoTest, PythonReadsItWithOpenCvFileStorage) {
  // Debian's interpreter, where python3-opencv installs cv2 (a python3 earlier on PATH, such as a
  // pyenv one, usually lacks it).
  const std::string python = "/usr/bin/python3";
  if (std::system((python + " -c 'import cv2' > /dev/null 2>&1").c_str()) != 0) {
    GTEST_SKIP() << python << " with cv2 (Debian package python3-opencv) is not installed";
  }
  const GenericCamera camera = SmallCamera();
  const std::string path = TempPath("for_python.json");
  std::string error;
  ASSERT_TRUE(WriteModel(path, camera, {}, {}, &error)) << error;
  const std::string script = TempPath("read.py");
  ASSERT_TRUE(
      WriteFileAtomically(script,
                          "import sys, cv2\n"
                          "fs = cv2.FileStorage(sys.argv[1], cv2.FILE_STORAGE_READ)\n"
                          "rays = fs.getNode('rays').mat()\n"
                          "mask = fs.getNode('validity_mask').getNode('cells').mat()\n"
                          "ctrl = fs.getNode('interpolant').getNode('directions').mat()\n"
                          "assert int(fs.getNode('image_width').real()) == 64\n"
                          "assert fs.getNode('kind').string() == 'central'\n"
                          "assert rays.shape == (47, 9), rays.shape\n"
                          "assert mask.shape == (6, 8) and mask[0, 0] == 0 and mask[0, 1] == 1\n"
                          "assert ctrl.shape[1] == 3\n",
                          &error));
  EXPECT_EQ(std::system((python + " " + script + " " + path).c_str()), 0);
}

}  // namespace
}  // namespace raycal
