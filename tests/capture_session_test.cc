// Headless capture sessions on rendered pinhole sequences whose right answers are known: which
// frames the rules must accept, which they must reject and why.
#include "acquire/capture_session.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <csignal>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "acquire/captured_set.h"
#include "calib/atomic_file.h"
#include "tests/capture_test_scene.h"

namespace raycal {
namespace {

using testing::DefaultScene;
using testing::PinholeScene;
using testing::TemporaryPath;
using testing::VectorSource;

struct SessionRun {
  std::vector<FrameDecision> decisions;
  std::string error;
  StepResult last = StepResult::kFrame;
};

// Steps the session until the source ends or fails.
SessionRun StepToEnd(CaptureSession* session) {
  SessionRun run;
  while (true) {
    FrameDecision decision;
    run.last = session->Step(&decision, &run.error);
    if (run.last == StepResult::kFrame) run.decisions.push_back(decision);
    if (run.last == StepResult::kEndOfStream) {
      // The frames accepted are saved by the writer thread: on disk once it has drained.
      if (!session->WaitSaved(&run.error)) run.last = StepResult::kError;
      return run;
    }
    if (run.last == StepResult::kError) return run;
  }
}

class CaptureSessionTest : public ::testing::Test {
 protected:
  std::unique_ptr<CaptureSession> Start(std::vector<cv::Mat> frames, bool independent,
                                        int lose_after = -1) {
    source_ = std::make_unique<VectorSource>(std::move(frames), lose_after);
    CaptureOptions options;
    options.independent_frames = independent;
    std::string error;
    auto session =
        CaptureSession::Create(source_.get(), scene_.board, set_dir_, options, nullptr, &error);
    EXPECT_NE(session, nullptr) << error;
    session_ = session.get();
    return session;
  }
  // The set on disk, once the session (alive) has saved every frame it accepted.
  CapturedSet ReadSet() {
    CapturedSet set;
    std::string error;
    if (session_ != nullptr) {
      EXPECT_TRUE(session_->WaitSaved(&error)) << error;
    }
    EXPECT_TRUE(ReadCapturedSet(set_dir_, &set, &error)) << error;
    return set;
  }
  void TearDown() override { std::filesystem::remove_all(set_dir_); }

  PinholeScene scene_ = DefaultScene();
  std::string set_dir_ =
      TemporaryPath(::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::unique_ptr<VectorSource> source_;
  CaptureSession* session_ = nullptr;  // the last one Start made; tests keep it alive
};

TEST_F(CaptureSessionTest, StillBoardInVideoIsAcceptedOnce) {
  std::vector<cv::Mat> frames;
  // The operator brings the board to rest: about 3.5 px per frame, then still.
  for (int i = 0; i < 3; ++i)
    frames.push_back(scene_.Render(scene_.Pose(-0.012 + 0.004 * i, 0.0, 0.6)));
  for (int i = 0; i < 6; ++i) frames.push_back(scene_.Render(scene_.Pose(0.0, 0.0, 0.6)));
  auto session = Start(frames, /*independent=*/false);
  ASSERT_NE(session, nullptr);
  const SessionRun run = StepToEnd(session.get());
  ASSERT_EQ(run.last, StepResult::kEndOfStream) << run.error;
  ASSERT_EQ(run.decisions.size(), frames.size());
  for (int i = 0; i < 5; ++i)
    EXPECT_EQ(run.decisions[i].verdict, FrameVerdict::kMoving)
        << i << ": " << run.decisions[i].reason;
  int accepted = 0;
  for (const FrameDecision& decision : run.decisions)
    accepted += decision.verdict == FrameVerdict::kAccepted;
  EXPECT_EQ(accepted, 1);
  // still_frames = 3: the third frame at rest is the first still one.
  EXPECT_EQ(run.decisions[5].verdict, FrameVerdict::kAccepted) << run.decisions[5].reason;
  for (int i = 6; i < 9; ++i) EXPECT_EQ(run.decisions[i].verdict, FrameVerdict::kNotNew);

  const CapturedSet set = ReadSet();
  ASSERT_EQ(set.frames.size(), 1u);
  EXPECT_EQ(set.frames[0].accept_reason.rfind("auto: still,", 0), 0u)
      << set.frames[0].accept_reason;
  ASSERT_TRUE(set.frames[0].detection.has_value());
  EXPECT_EQ(set.frames[0].detection->points.size(), 54u);
  EXPECT_EQ(set.board_spec, "checkerboard:9x6:0.03");
  // The stored detection is the full detector's on the saved frame, not the live one.
  std::string error;
  auto full = MakeDetector(scene_.board, DetectorOptions(), &error);
  ASSERT_NE(full, nullptr) << error;
  cv::Mat saved;
  ASSERT_TRUE(LoadFrame(set, 0, &saved, &error)) << error;
  Detection expected;
  ASSERT_TRUE(full->Detect(saved, &expected, &error)) << error;
  ASSERT_EQ(expected.points.size(), set.frames[0].detection->points.size());
  for (size_t i = 0; i < expected.points.size(); ++i) {
    EXPECT_EQ(set.frames[0].detection->points[i].point_id, expected.points[i].point_id);
    EXPECT_EQ(set.frames[0].detection->points[i].pixel, expected.points[i].pixel) << i;
  }
  const CaptureProgress progress = session->Progress();
  EXPECT_EQ(progress.rejected.at("moving"), 5);
  EXPECT_EQ(progress.rejected.at("not new"), 3);
}

TEST_F(CaptureSessionTest, RepeatedPoseIsRejectedAsAddingNothing) {
  const std::vector<cv::Mat> frames = {
      scene_.Render(scene_.Pose(0.0, 0.0, 0.6)), scene_.Render(scene_.Pose(0.0, 0.0, 0.6)),
      scene_.Render(scene_.Pose(0.0, 0.0, 0.6, 35.0)), scene_.Render(scene_.Pose(0.002, 0.0, 0.6))};
  auto session = Start(frames, /*independent=*/true);
  ASSERT_NE(session, nullptr);
  const SessionRun run = StepToEnd(session.get());
  ASSERT_EQ(run.decisions.size(), 4u) << run.error;
  EXPECT_EQ(run.decisions[0].verdict, FrameVerdict::kAccepted) << run.decisions[0].reason;
  EXPECT_EQ(run.decisions[1].verdict, FrameVerdict::kNotNew);
  EXPECT_NE(run.decisions[1].reason.find("repeats accepted board 0"), std::string::npos)
      << run.decisions[1].reason;
  EXPECT_EQ(run.decisions[2].verdict, FrameVerdict::kAccepted) << run.decisions[2].reason;
  EXPECT_NEAR(run.decisions[2].coverage.pose.tilt_rad * 180 / 3.14159265, 35.0, 5.0);
  EXPECT_EQ(run.decisions[3].verdict, FrameVerdict::kNotNew) << run.decisions[3].reason;
  EXPECT_EQ(ReadSet().frames.size(), 2u);
}

TEST_F(CaptureSessionTest, BlurredFrameIsRejected) {
  const Eigen::Isometry3d pose = scene_.Pose(0.0, 0.0, 0.6, 20.0);
  const std::vector<cv::Mat> frames = {scene_.Render(pose, 3.5), scene_.Render(pose)};
  auto session = Start(frames, /*independent=*/true);
  ASSERT_NE(session, nullptr);
  const SessionRun run = StepToEnd(session.get());
  ASSERT_EQ(run.decisions.size(), 2u) << run.error;
  if (run.decisions[0].detection.found()) {  // a detector may also give up on the blurred board
    EXPECT_EQ(run.decisions[0].verdict, FrameVerdict::kBlurred) << run.decisions[0].reason;
    EXPECT_GT(run.decisions[0].edge_blur_px, 2.5);
  }
  EXPECT_EQ(run.decisions[1].verdict, FrameVerdict::kAccepted) << run.decisions[1].reason;
  EXPECT_LT(run.decisions[1].edge_blur_px, 1.3);
}

TEST(EnoughTest, AsksForFullBarsCoverageAndAHeldOutErrorNearTheResidual) {
  CaptureProgress progress;
  progress.diversity = {1.0, 1.0, 1.0, 1.0};
  progress.coverage_fraction = kEnoughCoverage;
  progress.rms_px = 0.2;
  progress.held_out_px = 0.35;
  EXPECT_TRUE(EnoughForCalibration(progress));
  // The calibration predicts new boards much worse than it fits the used ones: not enough.
  progress.held_out_px = 0.45;
  EXPECT_FALSE(EnoughForCalibration(progress));
  // A held-out error not yet known.
  progress.held_out_px = -1.0;
  EXPECT_FALSE(EnoughForCalibration(progress));
  // Very clean images: twice the residual is below the floor, which is enough.
  progress.rms_px = 0.017;
  progress.held_out_px = 0.034 * 2.0;
  EXPECT_TRUE(EnoughForCalibration(progress));
  progress.held_out_px = kEnoughHeldOutFloorPx * 1.1;
  EXPECT_FALSE(EnoughForCalibration(progress));
  // A bar not full, or too little coverage.
  progress.held_out_px = 0.03;
  progress.diversity.tilt = 0.9;
  EXPECT_FALSE(EnoughForCalibration(progress));
  progress.diversity.tilt = 1.0;
  progress.coverage_fraction = kEnoughCoverage - 0.01;
  EXPECT_FALSE(EnoughForCalibration(progress));
}

TEST(EdgeBlurTest, MeasuresTheBlurSigma) {
  const PinholeScene scene = DefaultScene();
  const Eigen::Isometry3d pose = scene.Pose(0.0, 0.0, 0.6, 15.0);
  BoardRegion region;
  BoardRegionOf(scene.board, scene.Truth(pose), cv::Size(scene.width, scene.height), &region);
  const double sharp = EdgeBlurPx(scene.Render(pose), region);
  EXPECT_GT(sharp, 0.5);
  EXPECT_LT(sharp, 1.3);
  for (double sigma : {2.0, 3.0, 4.0}) {
    // The render adds 0.5 px of anti-aliasing blur and the Sobel kernel about 0.6.
    const double expected = std::sqrt(sigma * sigma + sharp * sharp);
    EXPECT_NEAR(EdgeBlurPx(scene.Render(pose, sigma), region), expected, 0.2 * expected) << sigma;
  }
  EXPECT_TRUE(
      std::isinf(EdgeBlurPx(cv::Mat(scene.height, scene.width, CV_8UC1, cv::Scalar(90)), region)));
}

TEST(PointMotionTest, LargestMotionOfCommonPoints) {
  Detection a, b;
  a.points = {{0, {10, 10}}, {1, {20, 10}}, {5, {30, 30}}};
  b.points = {{1, {23, 14}}, {5, {30, 31}}, {7, {0, 0}}};
  int common = 0;
  EXPECT_DOUBLE_EQ(MaxPointMotionPx(a, b, &common), 5.0);
  EXPECT_EQ(common, 2);
  EXPECT_TRUE(std::isinf(MaxPointMotionPx(a, Detection(), &common)));
  EXPECT_EQ(common, 0);
}

TEST_F(CaptureSessionTest, BoardOffTheCalibratedRegionIsFlagged) {
  const std::vector<cv::Mat> frames = {scene_.Render(scene_.Pose(0.0, 0.0, 0.6)),
                                       scene_.Render(scene_.Pose(0.05, 0.02, 0.6, 30.0)),
                                       scene_.Render(scene_.Pose(-0.04, -0.02, 0.55, 30.0, 0.0)),
                                       // The upper left corner, far from the three above.
                                       scene_.Render(scene_.Pose(-0.24, -0.17, 0.7, 10.0))};
  auto session = Start(frames, /*independent=*/true);
  ASSERT_NE(session, nullptr);
  const SessionRun run = StepToEnd(session.get());
  ASSERT_EQ(run.decisions.size(), 4u) << run.error;
  for (int i = 1; i < 3; ++i) {
    EXPECT_EQ(run.decisions[i].verdict, FrameVerdict::kAccepted) << run.decisions[i].reason;
    EXPECT_TRUE(run.decisions[i].coverage.joinable);
    EXPECT_EQ(run.decisions[i].coverage.against, "first grid");
  }
  const FrameDecision& far = run.decisions[3];
  ASSERT_TRUE(far.detection.found());
  EXPECT_EQ(far.coverage.against, "calibrated region");
  EXPECT_FALSE(far.coverage.joinable);
  EXPECT_LT(far.coverage.overlap_points, 8);
  // Flagged, and accepted all the same: later boards may chain it to the calibrated region.
  EXPECT_EQ(far.verdict, FrameVerdict::kAccepted);
  const CapturedSet set = ReadSet();
  ASSERT_EQ(set.frames.size(), 4u);
  EXPECT_NE(set.frames[3].accept_reason.find("not joinable yet"), std::string::npos)
      << set.frames[3].accept_reason;
  EXPECT_NE(set.frames[1].accept_reason.find("joins:"), std::string::npos)
      << set.frames[1].accept_reason;
}

TEST_F(CaptureSessionTest, UndoRemovesTheLastFrameEverywhere) {
  const std::vector<cv::Mat> frames = {scene_.Render(scene_.Pose(0.0, 0.0, 0.6)),
                                       scene_.Render(scene_.Pose(0.12, 0.0, 0.6))};
  auto session = Start(frames, /*independent=*/true);
  ASSERT_NE(session, nullptr);
  const SessionRun run = StepToEnd(session.get());
  ASSERT_EQ(session->Progress().accepted, 2) << run.error;
  const double covered = session->coverage()->CoveredFraction(1);
  std::string error;
  ASSERT_TRUE(session->UndoLast(&error)) << error;
  EXPECT_EQ(session->Progress().accepted, 1);
  EXPECT_EQ(session->coverage()->boards().size(), 1u);
  EXPECT_LT(session->coverage()->CoveredFraction(1), covered);
  EXPECT_EQ(ReadSet().frames.size(), 1u);
  EXPECT_FALSE(std::filesystem::exists(set_dir_ + "/0001.png"));
  ASSERT_TRUE(session->UndoLast(&error)) << error;
  EXPECT_FALSE(session->UndoLast(&error));
  EXPECT_NE(error.find("no accepted frame"), std::string::npos);
}

TEST_F(CaptureSessionTest, KeyAcceptsWhatTheRulesRejectAndSaysSo) {
  const std::vector<cv::Mat> frames = {scene_.Render(scene_.Pose(0.0, 0.0, 0.6)),
                                       scene_.Render(scene_.Pose(0.0, 0.0, 0.6))};
  auto session = Start(frames, /*independent=*/true);
  ASSERT_NE(session, nullptr);
  session->SetAutoAccept(false);
  FrameDecision decision;
  std::string error;
  ASSERT_EQ(session->Step(&decision, &error), StepResult::kFrame) << error;
  EXPECT_EQ(decision.verdict, FrameVerdict::kAcceptable);
  ASSERT_TRUE(session->AcceptNow(&error)) << error;
  EXPECT_FALSE(session->AcceptNow(&error));  // the same frame twice
  ASSERT_EQ(session->Step(&decision, &error), StepResult::kFrame) << error;
  EXPECT_EQ(decision.verdict, FrameVerdict::kNotNew);
  ASSERT_TRUE(session->AcceptNow(&error)) << error;
  const CapturedSet set = ReadSet();
  ASSERT_EQ(set.frames.size(), 2u);
  EXPECT_EQ(set.frames[0].accept_reason.rfind("key: passes every rule", 0), 0u)
      << set.frames[0].accept_reason;
  EXPECT_EQ(set.frames[1].accept_reason.rfind("key: not new", 0), 0u)
      << set.frames[1].accept_reason;
  EXPECT_EQ(session->Progress().rejected.count("not new"), 0u);
}

TEST_F(CaptureSessionTest, LostCameraEndsWithAValidSet) {
  std::vector<cv::Mat> frames = {scene_.Render(scene_.Pose(0.0, 0.0, 0.6)),
                                 scene_.Render(scene_.Pose(0.1, 0.0, 0.6)),
                                 scene_.Render(scene_.Pose(-0.1, 0.0, 0.6))};
  auto session = Start(frames, /*independent=*/true, /*lose_after=*/2);
  ASSERT_NE(session, nullptr);
  const SessionRun run = StepToEnd(session.get());
  EXPECT_EQ(run.last, StepResult::kError);
  EXPECT_NE(run.error.find("camera was lost"), std::string::npos) << run.error;
  EXPECT_NE(run.error.find(set_dir_ + " is valid and holds the 2 frames"), std::string::npos)
      << run.error;
  EXPECT_EQ(ReadSet().frames.size(), 2u);
}

TEST_F(CaptureSessionTest, FailedWriteKeepsEveryFrameAcceptedBefore) {
  std::vector<cv::Mat> frames = {scene_.Render(scene_.Pose(0.0, 0.0, 0.6)),
                                 scene_.Render(scene_.Pose(0.1, 0.0, 0.6))};
  auto session = Start(frames, /*independent=*/true);
  ASSERT_NE(session, nullptr);
  FrameDecision decision;
  std::string error;
  ASSERT_EQ(session->Step(&decision, &error), StepResult::kFrame) << error;
  ASSERT_EQ(decision.verdict, FrameVerdict::kAccepted) << decision.reason;
  ASSERT_TRUE(session->WaitSaved(&error));  // the first frame is on disk before the disk is full
  // A full disk, as the process sees it: every write beyond 1 KiB fails (EFBIG, not a signal).
  std::signal(SIGXFSZ, SIG_IGN);
  rlimit old_limit{};
  getrlimit(RLIMIT_FSIZE, &old_limit);
  rlimit small = old_limit;
  small.rlim_cur = 1024;
  setrlimit(RLIMIT_FSIZE, &small);
  // The second frame is accepted at once (the preview does not wait for the disk); its write
  // fails on the writer thread, which the session reports when waited for and at the next Step.
  const StepResult step = session->Step(&decision, &error);
  EXPECT_EQ(step, StepResult::kFrame) << error;
  EXPECT_EQ(decision.verdict, FrameVerdict::kAccepted) << decision.reason;
  const bool saved = session->WaitSaved(&error);
  setrlimit(RLIMIT_FSIZE, &old_limit);
  EXPECT_FALSE(saved);
  EXPECT_NE(error.find("could not save a frame"), std::string::npos) << error;
  EXPECT_NE(error.find("holds the 1 frames saved so far"), std::string::npos) << error;
  std::string step_error;
  EXPECT_EQ(session->Step(&decision, &step_error), StepResult::kError);
  EXPECT_EQ(step_error, error);
  session_ = nullptr;  // the set is read as it is, without waiting for saves
  const CapturedSet set = ReadSet();
  EXPECT_EQ(set.frames.size(), 1u);
}

TEST_F(CaptureSessionTest, FinishCalibratesAndWritesModelCoverageAndSummary) {
  std::vector<cv::Mat> frames;
  const auto& poses = testing::VariedPoses();
  for (size_t i = 0; i + 1 < poses.size(); ++i) {
    const auto& p = poses[i];
    frames.push_back(scene_.Render(scene_.Pose(p[0], p[1], p[2], p[3], p[4])));
  }
  frames.push_back(frames[3].clone());  // a repeat, rejected
  auto session = Start(frames, /*independent=*/true);
  ASSERT_NE(session, nullptr);
  const SessionRun run = StepToEnd(session.get());
  ASSERT_EQ(run.last, StepResult::kEndOfStream) << run.error;
  EXPECT_EQ(run.decisions.back().verdict, FrameVerdict::kNotNew);
  CaptureResult result;
  std::string error;
  ASSERT_TRUE(session->Finish(&result, &error)) << error;
  EXPECT_TRUE(result.calibrated) << result.calibration_note;
  EXPECT_EQ(result.frames, session->Progress().accepted);
  EXPECT_TRUE(std::filesystem::exists(result.coverage_path));
  if (result.calibrated) {
    EXPECT_EQ(result.model_path, set_dir_ + "/model.json");
    EXPECT_TRUE(std::filesystem::exists(result.model_path));
    EXPECT_FALSE(result.statistics.empty());
  }
  std::string text;
  ASSERT_TRUE(ReadFile(result.summary_path, &text, &error)) << error;
  const nlohmann::json summary = nlohmann::json::parse(text);
  EXPECT_EQ(summary["format"], "raycal-capture-summary");
  EXPECT_EQ(summary["frames_seen"], frames.size());
  EXPECT_EQ(summary["accepted"], result.frames);
  EXPECT_EQ(summary["rejected"]["not new"], 1);
  EXPECT_EQ(summary["boards"].size(), static_cast<size_t>(result.frames));

  // The background calibration took every accepted frame before the summary was written: its
  // region and residual are the summary's, and they are those of a good calibration (exact
  // renders of a pinhole, 11 boards over the image).
  const CaptureProgress progress = session->Progress();
  EXPECT_EQ(progress.calibration_pending, 0);
  EXPECT_DOUBLE_EQ(summary["calibrated_fraction"].get<double>(), progress.calibrated_fraction);
  ASSERT_TRUE(summary.contains("rms_px")) << text;
  EXPECT_DOUBLE_EQ(summary["rms_px"].get<double>(), progress.rms_px);
  // Measured: 0.353 of the image, 0.017 px; allowed 0.30 and 0.05 px.
  EXPECT_GT(progress.calibrated_fraction, 0.30);
  EXPECT_LT(progress.rms_px, 0.05);
  // The held-out error of the latest boards, each posed from the rays before its own joined: known
  // once the calibration grows, and small on exact renders. Measured: 0.034 px (against a residual
  // of 0.017 px); allowed 0.1 px.
  EXPECT_GE(progress.held_out_px, 0.0);
  EXPECT_LT(progress.held_out_px, 0.1);
  ASSERT_TRUE(summary.contains("held_out_px")) << text;
  EXPECT_DOUBLE_EQ(summary["held_out_px"].get<double>(), progress.held_out_px);
  EXPECT_NE(progress.OneLine().find(" | held-out "), std::string::npos) << progress.OneLine();
  // The region the window outlines: the calibrator's mask, as many cells as the fraction says.
  const ValidityMask region = session->CalibratedRegion();
  ASSERT_FALSE(region.cells.empty());
  int cells = 0;
  for (uint8_t cell : region.cells) cells += cell != 0;
  EXPECT_NEAR(static_cast<double>(cells) / region.cells.size(), progress.calibrated_fraction, 0.05);
  EXPECT_TRUE(region.Contains(Eigen::Vector2d(scene_.width / 2.0, scene_.height / 2.0)));
  // The handoff's model (the calibration job on the set): every accepted frame used.
  ASSERT_TRUE(ReadFile(result.model_path, &text, &error)) << error;
  const nlohmann::json statistics = nlohmann::json::parse(text)["statistics"];
  EXPECT_EQ(statistics["num_images_used"], result.frames);
  // Measured: 0.372 of the image, 0.038 px; allowed 0.30 and 0.1 px.
  EXPECT_GT(statistics["calibrated_fraction"].get<double>(), 0.30);
  EXPECT_LT(statistics["rms_reprojection_px"].get<double>(), 0.1);
}

}  // namespace
}  // namespace raycal
