// The coverage map of a headless session on a replay of a rendered set (acquire/render) matches
// the union of the accepted boards' regions by the ground truth (gt/points.json): the session's
// map comes from the live detections, the truth from the exact projections of the board points.
#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "acquire/capture_session.h"
#include "acquire/render/renderer.h"
#include "calib/atomic_file.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"
#include "tests/capture_test_scene.h"

namespace raycal {
namespace {

// Truth regions of frame `index` in points.json.
Detection TruthOf(const nlohmann::json& points, size_t index) {
  Detection detection;
  for (const nlohmann::json& point : points["frames"][index]["points"])
    if (point["visible"].get<bool>())
      detection.points.push_back(
          {point["id"].get<int>(),
           Eigen::Vector2d(point["pixel"][0].get<double>(), point["pixel"][1].get<double>())});
  return detection;
}

class CoverageTruthTest : public ::testing::TestWithParam<std::string> {};

TEST_P(CoverageTruthTest, CoverageMatchesTheUnionOfTruthRegions) {
  std::string error;
  const std::unique_ptr<AnalyticCamera> camera = MakeAnalyticCamera(GetParam(), 0, 0, &error);
  ASSERT_NE(camera, nullptr) << error;
  Board board;
  ASSERT_TRUE(ParseBoardSpec("checkerboard:9x6:0.04", &board, &error)) << error;
  SyntheticRigOptions rig;
  rig.num_images = 8;
  rig.seed = 5;
  std::vector<SyntheticView> views;
  ASSERT_TRUE(MakeSyntheticViews(*camera, board, rig, &views, &error)) << error;
  const std::string input = testing::TemporaryPath("truth_input_" + GetParam());
  const std::string output = testing::TemporaryPath("truth_output_" + GetParam());
  RenderSetOptions render;
  render.write_rays = false;
  ASSERT_TRUE(RenderCapturedSet(*camera, board, views, render, input, &error)) << error;

  std::unique_ptr<FrameSource> source;
  ASSERT_TRUE(OpenFrameSource("replay:" + input, &source).ok());
  ASSERT_TRUE(source->Configure(StreamConfig()).ok());
  ASSERT_TRUE(source->Start().ok());
  CaptureOptions options;
  options.independent_frames = true;
  auto session = CaptureSession::Create(source.get(), board, output, options, nullptr, &error);
  ASSERT_NE(session, nullptr) << error;
  std::vector<uint64_t> accepted;
  while (true) {
    FrameDecision decision;
    const StepResult step = session->Step(&decision, &error);
    ASSERT_NE(step, StepResult::kError) << error;
    if (step == StepResult::kEndOfStream) break;
    if (decision.verdict == FrameVerdict::kAccepted) accepted.push_back(decision.frame);
  }
  ASSERT_GE(accepted.size(), views.size() * 3 / 4) << "too few rendered frames accepted";

  std::string text;
  ASSERT_TRUE(ReadFile(input + "/gt/points.json", &text, &error)) << error;
  const nlohmann::json points = nlohmann::json::parse(text);
  const CoverageMap& measured = *session->coverage();
  cv::Mat truth = cv::Mat::zeros(measured.height(), measured.width(), CV_16UC1);
  for (uint64_t frame : accepted) {
    BoardRegion region;
    BoardRegionOf(board, TruthOf(points, frame), cv::Size(measured.width(), measured.height()),
                  &region);
    cv::Mat roi = truth(region.box);
    cv::add(roi, 1, roi, region.mask, CV_16U);
  }
  const cv::Mat measured_covered = measured.counts() > 0;
  const cv::Mat truth_covered = truth > 0;
  const double intersection = cv::countNonZero(measured_covered & truth_covered);
  const double union_px = cv::countNonZero(measured_covered | truth_covered);
  ASSERT_GT(union_px, 0);
  const double same_count = cv::countNonZero(measured.counts() == truth);
  std::cout << GetParam() << ": " << accepted.size() << "/" << views.size()
            << " frames accepted, IoU " << intersection / union_px << ", same count on "
            << same_count / (measured.width() * measured.height()) << " of the pixels\n";
  EXPECT_GT(intersection / union_px, 0.95) << "covered pixels: measured vs truth IoU";
  EXPECT_GT(same_count / (measured.width() * measured.height()), 0.97)
      << "pixels with the truth's count";
  // The session's writer thread may still be saving (a frame, session.json): it drains when the
  // session ends, before the folders go.
  session.reset();
  std::filesystem::remove_all(input);
  std::filesystem::remove_all(output);
}

INSTANTIATE_TEST_SUITE_P(Cameras, CoverageTruthTest, ::testing::Values("pinhole", "fisheye"));

}  // namespace
}  // namespace raycal
