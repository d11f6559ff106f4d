// The renderer's images agree with the analytic ground truth: corners, circle centres and ChArUco
// corners found in them sit where the cameras project the board points; sets and ground truth
// files are complete and readable, and detections are scored against them.
#include "acquire/render/renderer.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/board_kinds.h"
#include "acquire/captured_set.h"
#include "acquire/detector.h"
#include "acquire/render/ground_truth.h"
#include "calib/atomic_file.h"
#include "drivers/replay/image_folder.h"

namespace raycal {
namespace {

struct Scene {
  std::unique_ptr<AnalyticCamera> camera;
  Board board;
  std::vector<SyntheticView> views;
};

Scene MakeScene(const std::string& camera_name, const std::string& spec, int images,
                uint64_t seed = 1, double max_tilt_deg = 60.0) {
  Scene scene;
  std::string error;
  scene.camera = MakeAnalyticCamera(camera_name, 0, 0, &error);
  EXPECT_NE(scene.camera, nullptr) << error;
  EXPECT_TRUE(ParseBoardSpec(spec, &scene.board, &error)) << error;
  SyntheticRigOptions options;
  options.num_images = images;
  options.seed = seed;
  options.max_tilt_rad = max_tilt_deg * 3.14159265358979323846 / 180.0;
  EXPECT_TRUE(MakeSyntheticViews(*scene.camera, scene.board, options, &scene.views, &error))
      << error;
  return scene;
}

std::vector<double> Sorted(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values;
}

// A folder under the temporary directory, unique to this process, removed if it exists.
std::string EmptyTempDir(const std::string& name) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / (name + "_" + std::to_string(getpid()))).string();
  std::filesystem::remove_all(dir);
  return dir;
}

RenderOptions NoiseFree() {
  RenderOptions options;
  options.noise_sigma = 0.0;
  options.blur_sigma_px = 0.0;
  options.supersample = 4;
  return options;
}

std::unique_ptr<BoardRenderer> MakeRenderer(const Scene& scene, const RenderOptions& options) {
  std::string error;
  auto renderer = BoardRenderer::Create(*scene.camera, scene.board, options, &error);
  EXPECT_NE(renderer, nullptr) << error;
  return renderer;
}

bool FarFromBorder(const Eigen::Vector2d& pixel, const cv::Mat& image, double margin) {
  return pixel.x() > margin && pixel.y() > margin && pixel.x() < image.cols - 1 - margin &&
         pixel.y() < image.rows - 1 - margin;
}

// Smallest distance in pixels from a point to its grid neighbours, for the corner windows.
double NeighbourSpacing(const Board& board, const SyntheticView& view, size_t index) {
  double spacing = 1e9;
  for (const Match& other : view.matches.matches) {
    const int dc = std::abs(other.point_id % board.PointCols() -
                            view.matches.matches[index].point_id % board.PointCols());
    const int dr = std::abs(other.point_id / board.PointCols() -
                            view.matches.matches[index].point_id / board.PointCols());
    if (dc + dr == 1)
      spacing = std::min(spacing, (other.pixel - view.matches.matches[index].pixel).norm());
  }
  return spacing;
}

// cornerSubPix, started 1 px off, converges to the ground-truth corners: no bias (which a
// pixel-centre or sub-sample offset error would show), small spread. The spread left is
// cornerSubPix's own on curved, tilted corners; the images are blurred (sigma 1 px) as it expects.
void ExpectCornersAtGroundTruth(const std::string& camera_name, const std::string& spec) {
  const Scene scene = MakeScene(camera_name, spec, 4);
  RenderOptions options = NoiseFree();
  options.supersample = 6;
  options.blur_sigma_px = 1.0;
  const auto renderer = MakeRenderer(scene, options);
  std::vector<double> distances;
  Eigen::Vector2d bias = Eigen::Vector2d::Zero();
  for (size_t k = 0; k < scene.views.size(); ++k) {
    const cv::Mat image = renderer->Render(scene.views[k].cam_from_board, static_cast<int>(k));
    for (size_t i = 0; i < scene.views[k].matches.matches.size(); ++i) {
      const Match& match = scene.views[k].matches.matches[i];
      const double spacing = NeighbourSpacing(scene.board, scene.views[k], i);
      // cornerSubPix needs a window inside the squares around the corner.
      const int half_window = std::min(4, static_cast<int>(spacing / 2.5));
      if (half_window < 2 || !FarFromBorder(match.pixel, image, half_window + 3)) continue;
      std::vector<cv::Point2f> corner = {cv::Point2f(static_cast<float>(match.pixel.x() + 0.8),
                                                     static_cast<float>(match.pixel.y() - 0.6))};
      cv::cornerSubPix(
          image, corner, cv::Size(half_window, half_window), cv::Size(-1, -1),
          cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 100, 1e-4));
      const Eigen::Vector2d error = Eigen::Vector2d(corner[0].x, corner[0].y) - match.pixel;
      bias += error;
      distances.push_back(error.norm());
    }
  }
  ASSERT_GT(distances.size(), 80u) << camera_name;
  bias /= distances.size();
  std::sort(distances.begin(), distances.end());
  double sum2 = 0;
  for (double d : distances) sum2 += d * d;
  const double rms = std::sqrt(sum2 / distances.size());
  const double p95 = distances[distances.size() * 95 / 100];
  std::cout << camera_name << ": " << distances.size() << " corners, bias " << bias.transpose()
            << " px, rms " << rms << " px, 95% within " << p95 << " px\n";
  EXPECT_LT(bias.norm(), 0.02) << camera_name;
  EXPECT_LT(rms, 0.05) << camera_name;
  EXPECT_LT(p95, 0.1) << camera_name;
}

TEST(Renderer, CheckerboardCornersAreWhereThePinholeProjectsThem) {
  ExpectCornersAtGroundTruth("pinhole", "checkerboard:9x6:0.03");
}

TEST(Renderer, CheckerboardCornersAreWhereTheFisheyeProjectsThem) {
  ExpectCornersAtGroundTruth("fisheye", "checkerboard:7x5:0.04");
}

TEST(Renderer, CircleCentroidsAreWhereThePinholeProjectsTheCentres) {
  for (const char* spec : {"circles:7x5:0.03", "acircles:4x7:0.02"}) {
    const Scene scene = MakeScene("pinhole", spec, 4, 3, 40.0);
    const auto renderer = MakeRenderer(scene, NoiseFree());
    int checked = 0;
    for (size_t k = 0; k < scene.views.size(); ++k) {
      const cv::Mat image = renderer->Render(scene.views[k].cam_from_board, static_cast<int>(k));
      for (size_t i = 0; i < scene.views[k].matches.matches.size(); ++i) {
        const Match& match = scene.views[k].matches.matches[i];
        // Dark-weighted centroid over a window holding the disk and a little white around it.
        const double spacing = NeighbourSpacing(scene.board, scene.views[k], i);
        const int r = static_cast<int>(0.5 * spacing);
        if (r < 4 || !FarFromBorder(match.pixel, image, r + 1)) continue;
        const int u0 = static_cast<int>(std::lround(match.pixel.x()));
        const int v0 = static_cast<int>(std::lround(match.pixel.y()));
        double sum = 0, su = 0, sv = 0;
        for (int v = v0 - r; v <= v0 + r; ++v) {
          for (int u = u0 - r; u <= u0 + r; ++u) {
            const double weight = std::max(0.0, 230.0 - image.at<uint8_t>(v, u));
            sum += weight, su += weight * u, sv += weight * v;
          }
        }
        // Perspective and distortion move the centroid of the imaged disk off the image of its
        // centre; the truth to compare with is the area centroid of the disk's projected outline.
        const double radius =
            KindSupport(scene.board.kind).circle_radius_in_squares * scene.board.square_m;
        std::vector<Eigen::Vector2d> outline;
        for (int a = 0; a < 720; ++a) {
          const double angle = a * 2.0 * 3.14159265358979323846 / 720;
          Eigen::Vector2d pixel;
          ASSERT_TRUE(scene.camera->Project(
              BoardPointInCam(
                  scene.views[k].cam_from_board,
                  match.x_in_board + radius * Eigen::Vector2d(std::cos(angle), std::sin(angle))),
              &pixel));
          outline.push_back(pixel);
        }
        double area = 0;
        Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
        for (size_t a = 0; a < outline.size(); ++a) {
          const Eigen::Vector2d& p = outline[a];
          const Eigen::Vector2d& q = outline[(a + 1) % outline.size()];
          const double cross = p.x() * q.y() - q.x() * p.y();
          area += cross / 2;
          centroid += (p + q) * cross / 6;
        }
        centroid /= area;
        EXPECT_LT((Eigen::Vector2d(su / sum, sv / sum) - centroid).norm(), 0.05)
            << spec << " view " << k << " point " << match.point_id;
        EXPECT_LT((centroid - match.pixel).norm(), 0.5) << "the disk centre is inside";
        ++checked;
      }
    }
    EXPECT_GT(checked, 40) << spec;
  }
}

TEST(Renderer, CharucoMarkersAndCornersDetectAtGroundTruth) {
  const Scene scene = MakeScene("pinhole", "charuco:7x5:0.04:0.03:DICT_4X4_50", 3, 1, 30.0);
  const auto renderer = MakeRenderer(scene, NoiseFree());
  const auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  const auto charuco = cv::aruco::CharucoBoard::create(7, 5, 0.04f, 0.03f, dictionary);
  int checked = 0;
  for (size_t k = 0; k < scene.views.size(); ++k) {
    const cv::Mat image = renderer->Render(scene.views[k].cam_from_board, static_cast<int>(k));
    std::vector<std::vector<cv::Point2f>> markers;
    std::vector<int> marker_ids;
    cv::aruco::detectMarkers(image, dictionary, markers, marker_ids);
    EXPECT_GE(marker_ids.size(), 12u) << "view " << k << " of 17 markers";
    std::vector<cv::Point2f> corners;
    std::vector<int> ids;
    cv::aruco::interpolateCornersCharuco(markers, marker_ids, image, charuco, corners, ids);
    // The interpolation assumes no distortion; refine as the project's detector does.
    if (!corners.empty()) {
      cv::cornerSubPix(
          image, corners, cv::Size(4, 4), cv::Size(-1, -1),
          cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 100, 1e-4));
    }
    for (size_t i = 0; i < ids.size(); ++i) {
      const auto match =
          std::find_if(scene.views[k].matches.matches.begin(), scene.views[k].matches.matches.end(),
                       [&](const Match& m) { return m.point_id == ids[i]; });
      ASSERT_NE(match, scene.views[k].matches.matches.end()) << "id " << ids[i];
      EXPECT_LT(std::hypot(corners[i].x - match->pixel.x(), corners[i].y - match->pixel.y()), 0.3)
          << "view " << k << " corner " << ids[i];
      ++checked;
    }
  }
  EXPECT_GT(checked, 40);
}

TEST(Renderer, ShadesNoiseAndEmptyPixelsAreAsDocumented) {
  const Scene scene = MakeScene("fisheye", "checkerboard:7x5:0.04", 1);
  RenderOptions options = NoiseFree();
  const cv::Mat clean = MakeRenderer(scene, options)->Render(scene.views[0].cam_from_board, 0);
  EXPECT_EQ(clean.type(), CV_8UC1);
  EXPECT_EQ(clean.at<uint8_t>(0, 0), 0) << "outside the image circle";
  EXPECT_EQ(clean.at<uint8_t>(240, 3), 0) << "outside the image circle";
  const int background = std::count(clean.begin<uint8_t>(), clean.end<uint8_t>(), 128);
  EXPECT_GT(background, 0.3 * clean.total()) << "rays missing the board see mid grey";
  EXPECT_GT(std::count(clean.begin<uint8_t>(), clean.end<uint8_t>(), 25), 500) << "black squares";
  EXPECT_GT(std::count(clean.begin<uint8_t>(), clean.end<uint8_t>(), 230), 500) << "white";

  options.noise_sigma = 4.0;
  options.vignetting = 0.3;
  const auto noisy_renderer = MakeRenderer(scene, options);
  const cv::Mat noisy = noisy_renderer->Render(scene.views[0].cam_from_board, 0);
  EXPECT_EQ(cv::norm(noisy, noisy_renderer->Render(scene.views[0].cam_from_board, 0), cv::NORM_INF),
            0)
      << "seeded by the image index";
  EXPECT_GT(cv::norm(noisy, noisy_renderer->Render(scene.views[0].cam_from_board, 1), cv::NORM_INF),
            0);
  EXPECT_EQ(noisy.at<uint8_t>(0, 0), 0) << "pixels without rays stay black";
  // Where the clean image is background, the noisy one is 128 times the vignetting gain plus
  // noise of the requested sigma.
  double sum2 = 0;
  int n = 0;
  const double cx = 319.5, cy = 239.5;
  for (int v = 0; v < clean.rows; ++v) {
    for (int u = 0; u < clean.cols; ++u) {
      if (clean.at<uint8_t>(v, u) != 128) continue;
      const double gain =
          1.0 - 0.3 * ((u - cx) * (u - cx) + (v - cy) * (v - cy)) / (cx * cx + cy * cy);
      sum2 += std::pow(noisy.at<uint8_t>(v, u) - 128.0 * gain, 2);
      ++n;
    }
  }
  ASSERT_GT(n, 500);
  EXPECT_NEAR(std::sqrt(sum2 / n), 4.0, 0.4);

  std::string error;
  options.supersample = 0;
  EXPECT_EQ(BoardRenderer::Create(*scene.camera, scene.board, options, &error), nullptr);
  EXPECT_NE(error.find("supersampling"), std::string::npos) << error;
}

TEST(Renderer, NpyHeaderIsVersion1AndAligned) {
  const std::string npy = NpyFloat64({1.0, 2.0, 3.0, 4.0, 5.0, 6.0}, {1, 1, 6});
  ASSERT_GT(npy.size(), 10u);
  EXPECT_EQ(npy.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const size_t header = static_cast<uint8_t>(npy[8]) | static_cast<uint8_t>(npy[9]) << 8;
  EXPECT_EQ((10 + header) % 64, 0u);
  EXPECT_EQ(npy[10 + header - 1], '\n');
  EXPECT_NE(npy.find("'shape': (1, 1, 6)"), std::string::npos);
  EXPECT_NE(npy.find("'descr': '<f8'"), std::string::npos);
  double last = 0;
  std::memcpy(&last, npy.data() + npy.size() - 8, 8);
  EXPECT_EQ(last, 6.0);
  EXPECT_EQ(npy.size(), 10 + header + 6 * 8);
  EXPECT_NE(NpyFloat64({1.0}, {1}).find("'shape': (1,)"), std::string::npos);
}

TEST(Renderer, WritesAReadableCapturedSetWithGroundTruth) {
  const Scene scene = MakeScene("spherecata", "checkerboard:7x5:0.04", 3);
  const std::string dir = EmptyTempDir("raycal_render_test");
  RenderSetOptions options;
  int progress_calls = 0;
  options.progress = [&](int done, int all) {
    ++progress_calls;
    EXPECT_EQ(all, 3);
    EXPECT_EQ(done, progress_calls);
  };
  std::string error;
  ASSERT_TRUE(RenderCapturedSet(*scene.camera, scene.board, scene.views, options, dir, &error))
      << error;
  EXPECT_EQ(progress_calls, 3);

  CapturedSet set;
  ASSERT_TRUE(ReadCapturedSet(dir, &set, &error)) << error;
  ASSERT_EQ(set.frames.size(), 3u);
  EXPECT_EQ(set.board_spec, "checkerboard:7x5:0.04");
  EXPECT_EQ(set.width, 640);
  EXPECT_EQ(set.frames[1].accept_reason, "rendered");
  EXPECT_FALSE(set.frames[1].detection.has_value());
  cv::Mat frame;
  ASSERT_TRUE(LoadFrame(set, 2, &frame, &error)) << error;
  EXPECT_EQ(frame.type(), CV_8UC1);

  std::string text;
  ASSERT_TRUE(ReadFile(dir + "/gt/camera.json", &text, &error)) << error;
  const auto camera_json = nlohmann::json::parse(text);
  EXPECT_EQ(camera_json["name"], "spherecata");
  EXPECT_EQ(camera_json["central"], false);
  ASSERT_TRUE(ReadFile(dir + "/gt/poses.json", &text, &error)) << error;
  const auto poses = nlohmann::json::parse(text);
  ASSERT_EQ(poses["frames"].size(), 3u);
  EXPECT_EQ(poses["frames"][1]["file"], set.frames[1].file);
  EXPECT_DOUBLE_EQ(poses["frames"][1]["cam_from_board"]["translation_m"][2].get<double>(),
                   scene.views[1].cam_from_board.translation().z());
  EXPECT_DOUBLE_EQ(poses["frames"][1]["cam_from_board"]["rotation"][0][2].get<double>(),
                   scene.views[1].cam_from_board.linear()(0, 2));
  ASSERT_TRUE(ReadFile(dir + "/gt/points.json", &text, &error)) << error;
  const auto points = nlohmann::json::parse(text);
  const auto& frame_points = points["frames"][0]["points"];
  ASSERT_EQ(frame_points.size(), static_cast<size_t>(scene.board.NumPoints()));
  int visible = 0;
  for (const auto& p : frame_points) visible += p["visible"].get<bool>();
  EXPECT_EQ(visible, static_cast<int>(scene.views[0].matches.matches.size()));
  const Match& first = scene.views[0].matches.matches[0];
  EXPECT_DOUBLE_EQ(frame_points[first.point_id]["pixel"][0].get<double>(), first.pixel.x());

  ASSERT_TRUE(ReadFile(dir + "/gt/rays.npy", &text, &error)) << error;
  const size_t header = static_cast<uint8_t>(text[8]) | static_cast<uint8_t>(text[9]) << 8;
  EXPECT_NE(text.find("'shape': (480, 640, 6)"), std::string::npos);
  ASSERT_EQ(text.size(), 10 + header + 480 * 640 * 6 * 8);
  const double* rays = reinterpret_cast<const double*>(text.data() + 10 + header);
  Ray ray;
  ASSERT_TRUE(scene.camera->Unproject(Eigen::Vector2d(300, 200), &ray));
  EXPECT_EQ(rays[(200 * 640 + 300) * 6 + 1], ray.origin.y());
  EXPECT_EQ(rays[(200 * 640 + 300) * 6 + 5], ray.direction.z());
  EXPECT_TRUE(std::isnan(rays[0])) << "the corner pixel sees nothing";

  EXPECT_FALSE(RenderCapturedSet(*scene.camera, scene.board, scene.views, options, dir, &error));
  EXPECT_NE(error.find("not empty"), std::string::npos) << error;
  std::filesystem::remove_all(dir);
}

// `raycal eval-detect`'s scoring: errors are distances to the exact projection of the same board
// point, under the board's lattice symmetries, with the truth read back from the set's gt/ folder.
TEST(Renderer, DetectionsAreScoredAgainstTheSameBoardPoints) {
  std::string error;
  const Scene scene = MakeScene("pinhole", "checkerboard:9x6:0.04", 1);
  const Board& board = scene.board;
  const std::string dir = EmptyTempDir("raycal_gt_score_test");
  RenderSetOptions options;
  options.render.supersample = 2;
  options.write_rays = false;
  ASSERT_TRUE(RenderCapturedSet(*scene.camera, board, scene.views, options, dir, &error)) << error;

  // The truth read back is the truth of the view.
  GroundTruth truth;
  ASSERT_TRUE(ReadGroundTruth(dir, &truth, &error)) << error;
  ASSERT_EQ(truth.frames.size(), 1u);
  const GroundTruthFrame& frame = truth.frames[0];
  const GroundTruthFrame made = MakeGroundTruthFrame(*scene.camera, board, scene.views[0]);
  ASSERT_EQ(made.points.size(), frame.points.size());
  for (size_t i = 0; i < frame.points.size(); ++i) {
    EXPECT_TRUE(frame.points[i].visible) << i;
    EXPECT_EQ(made.points[i].pixel, frame.points[i].pixel) << i;
  }

  cv::Mat image;
  ASSERT_TRUE(ReadFrameImage(dir + "/" + frame.file, &image).ok());
  std::filesystem::remove_all(dir);
  const std::unique_ptr<Detector> detector = MakeDetector(board, {}, &error);
  ASSERT_NE(detector, nullptr) << error;
  Detection detection;
  ASSERT_TRUE(detector->Detect(image, &detection, &error)) << error;
  ASSERT_EQ(detection.points.size(), 54u) << "the board fills the view of a clean pinhole image";
  const DetectionScore score = ScoreDetection(board, frame, detection);
  ASSERT_EQ(score.errors_px.size(), 54u);
  EXPECT_EQ(score.unseen, 0);
  EXPECT_LT(*std::max_element(score.errors_px.begin(), score.errors_px.end()), 0.5);

  // One point moved by a known offset: its error changes by at most its original error around the
  // offset's length, no other error changes.
  Detection moved = detection;
  moved.points[20].pixel += Eigen::Vector2d(3.0, -4.0);
  const DetectionScore moved_score = ScoreDetection(board, frame, moved);
  ASSERT_EQ(moved_score.errors_px.size(), 54u);
  EXPECT_NEAR(moved_score.errors_px[20], 5.0, score.errors_px[20] + 1e-12);
  for (size_t i = 0; i < 54; ++i) {
    if (i == 20) continue;
    EXPECT_EQ(moved_score.errors_px[i], score.errors_px[i]) << i;
  }

  // Numbered from the opposite corner (a symmetry of the lattice): the same errors.
  Detection turned;
  for (auto it = detection.points.rbegin(); it != detection.points.rend(); ++it) {
    turned.points.push_back({board.NumPoints() - 1 - it->point_id, it->pixel});
  }
  EXPECT_EQ(Sorted(ScoreDetection(board, frame, turned).errors_px), Sorted(score.errors_px));

  // Two neighbours' ids swapped: both are a square's spacing off, not hidden by a nearest match.
  Detection swapped = detection;
  std::swap(swapped.points[20].pixel, swapped.points[21].pixel);
  const DetectionScore swapped_score = ScoreDetection(board, frame, swapped);
  const double spacing = (frame.points[21].pixel - frame.points[20].pixel).norm();
  EXPECT_GT(spacing, 10.0);
  EXPECT_NEAR(swapped_score.errors_px[20], spacing, 0.5);
  EXPECT_NEAR(swapped_score.errors_px[21], spacing, 0.5);

  // A detected point the truth does not see is counted, not scored.
  GroundTruthFrame partial = frame;
  partial.points[53].visible = false;
  const DetectionScore partial_score = ScoreDetection(board, partial, detection);
  EXPECT_EQ(partial_score.unseen, 1);
  EXPECT_EQ(partial_score.errors_px.size(), 53u);
}

TEST(Renderer, GroundTruthReadsBackAsWritten) {
  std::string error;
  const Scene scene = MakeScene("fisheye", "circles:5x4:0.04", 2);
  const std::string dir = EmptyTempDir("raycal_render_gt_test");
  RenderSetOptions options;
  options.render.supersample = 1;
  options.write_rays = false;
  ASSERT_TRUE(RenderCapturedSet(*scene.camera, scene.board, scene.views, options, dir, &error))
      << error;

  GroundTruth truth;
  ASSERT_TRUE(ReadGroundTruth(dir, &truth, &error)) << error;
  EXPECT_EQ(truth.camera_name, "fisheye");
  EXPECT_EQ(truth.width, 640);
  EXPECT_TRUE(truth.central);
  EXPECT_EQ(truth.board_spec, "circles:5x4:0.04");
  ASSERT_EQ(truth.frames.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(truth.frames[k].file, scene.views[k].matches.name);
    EXPECT_TRUE(truth.frames[k].cam_from_board.isApprox(scene.views[k].cam_from_board, 1e-15));
    ASSERT_EQ(truth.frames[k].points.size(), 20u);
    int visible = 0;
    for (const GroundTruthPoint& p : truth.frames[k].points) visible += p.visible;
    EXPECT_EQ(visible, static_cast<int>(scene.views[k].matches.matches.size()));
    for (const Match& m : scene.views[k].matches.matches) {
      EXPECT_EQ(truth.frames[k].points[m.point_id].pixel, m.pixel);
      EXPECT_EQ(truth.frames[k].points[m.point_id].x_in_board, m.x_in_board);
    }
  }
  const std::unique_ptr<AnalyticCamera> camera = GroundTruthCamera(truth, &error);
  ASSERT_NE(camera, nullptr) << error;
  EXPECT_EQ(camera->Parameters(), scene.camera->Parameters());

  truth.camera_parameters[0].second *= 1.001;
  EXPECT_EQ(GroundTruthCamera(truth, &error), nullptr);
  EXPECT_NE(error.find("parameters"), std::string::npos) << error;

  // A damaged file is named; frames of poses.json and points.json must agree.
  ASSERT_TRUE(
      WriteFileAtomically(dir + "/gt/points.json", "{\"version\": 1, \"frames\": [", &error));
  EXPECT_FALSE(ReadGroundTruth(dir, &truth, &error));
  EXPECT_NE(error.find("points.json"), std::string::npos) << error;
  ASSERT_TRUE(WriteFileAtomically(
      dir + "/gt/points.json", "{\"version\": 1, \"board\": \"circles:5x4:0.04\", \"frames\": []}",
      &error));
  EXPECT_FALSE(ReadGroundTruth(dir, &truth, &error));
  EXPECT_NE(error.find("disagree"), std::string::npos) << error;
  ASSERT_TRUE(WriteFileAtomically(dir + "/gt/camera.json", "{\"version\": 2}", &error));
  EXPECT_FALSE(ReadGroundTruth(dir, &truth, &error));
  EXPECT_NE(error.find("version 2"), std::string::npos) << error;
  std::filesystem::remove_all(dir);
  EXPECT_FALSE(ReadGroundTruth(dir, &truth, &error));
  EXPECT_NE(error.find("camera.json"), std::string::npos) << error;
}

}  // namespace
}  // namespace raycal
