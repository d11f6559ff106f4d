// The guided capture session: frames from a FrameSource, live detection, the acceptance
// rules, the captured set on disk, the incremental calibrator fed in the background, and the
// handoff to the full calibration. The window (acquire/capture_view.h) and the `raycal capture`
// command (tools/capture_command.cc) drive it; tests drive it headless on replays.
//
// Acceptance. A frame is acceptable when all of these hold, checked in this order; the first that
// fails is its rejection reason (counted in the summary, see docs/capture.md):
//   board     the board is detected with at least one complete cell;
//   complete  at least min_detected_fraction of the board's points are detected;
//   still     the points moved at most still_px since the previous frame, for still_frames
//             frames in a row; or the source's frames are independent still shots
//             (independent_frames, e.g. a replay of a captured set or of a folder of images: each
//             frame is its own still picture, and motion between two of them means nothing);
//   sharp     the edge blur measured on the board (EdgeBlurPx) is at most max_edge_blur_px;
//   new       it adds coverage or a new orientation/distance (CoverageMap::Evaluate).
// With auto acceptance on (always in headless runs) an acceptable frame is accepted; AcceptNow()
// (the operator's key) accepts the last frame if it shows a board, whatever the other rules say,
// and records that. Accepted frames carry their reason in session.json ("auto: ..." or "key: ...").
// Whether the board can join the calibration (overlap with the first grid or with the calibrated
// region) is reported and recorded, not required: a board off the calibrated region may join
// later through others.
//
// Saving: an accepted frame is queued for a writer thread, so the preview never waits for the disk.
// The writer re-detects it with the full-accuracy detector (for video; independent frames already
// are), stores that detection with the frame (CapturedSetWriter::AddFrame: the set on disk is
// valid at every moment), then feeds it to the calibrator. The coverage takes the live detection
// at once. Nothing accepted is lost on an ordinary end: Finish, UndoLast and the destructor wait
// for the queue to drain; a process killed outright loses only the frames still queued (about one
// frame's PNG encode and fsync). A failed write (disk full) or a lost camera stops the session with
// an error at the next Step; what was saved stays.
//
// Threads: every method is called from one thread (the preview's). The writer and the calibrator
// run on background threads fed through queues, so neither saving nor AddImage stalls the preview;
// Progress() reads their concurrent-safe progress.
#ifndef RAYCAL_ACQUIRE_CAPTURE_SESSION_H_
#define RAYCAL_ACQUIRE_CAPTURE_SESSION_H_

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

#include "acquire/coverage.h"
#include "acquire/detection.h"
#include "acquire/detector.h"
#include "calib/board.h"
#include "drivers/frame_source.h"

namespace raycal {

struct CaptureOptions {
  CoverageOptions coverage;
  bool auto_accept = true;
  // See "still" above.
  bool independent_frames = false;
  int still_frames = 3;
  double still_px = 0.75;
  double min_detected_fraction = 0.5;
  // Edge blur (pixels, Gaussian sigma equivalent): a sharp, anti-aliased edge measures about 0.8.
  double max_edge_blur_px = 2.0;
  // Cell size of the calibrated-region mask asked of the calibrator, pixels.
  int calibrated_cell_px = 8;
  // NextFrame timeout of one Step.
  std::chrono::milliseconds frame_timeout{200};

  [[nodiscard]] bool IsValid(std::string* error) const;
};

// Sharpness of a board in `image` (CV_8UC1, CV_16UC1 or CV_8UC3): the width of its edges, as the
// sigma in pixels of a Gaussian blur that would give a step edge of the board's contrast its
// steepest gradient: contrast / (sqrt(2 pi) * peak gradient), with the contrast the 2nd to 98th
// percentile grey range and the peak the 99th percentile of the gradient magnitude inside
// `region`. Independent of contrast and board size; infinity for a region without contrast.
double EdgeBlurPx(const cv::Mat& image, const BoardRegion& region);

// Largest motion, in pixels, of a point detected in both `a` and `b`; sets *common to the number
// of such points. Infinity when they share none.
double MaxPointMotionPx(const Detection& a, const Detection& b, int* common);

enum class FrameVerdict {
  kAccepted,
  kNoBoard,
  kIncomplete,
  kMoving,
  kBlurred,
  kNotNew,
  kAcceptable,  // passes every rule, auto acceptance off: waits for the operator's key
};
const char* FrameVerdictName(FrameVerdict verdict);  // "accepted", "no board", "incomplete", ...

// What the session decided about one frame.
struct FrameDecision {
  uint64_t frame = 0;  // index among the frames seen, from 0
  FrameVerdict verdict = FrameVerdict::kNoBoard;
  std::string reason;  // one phrase, e.g. "blurred (edge blur 3.1 px > 2.0 px)"
  Detection detection;
  CandidateCoverage coverage;
  double edge_blur_px = 0.0;
  bool still = false;
  int accepted_index = -1;  // index in the set when accepted
};

// The covered fraction of the visible pixels that "enough" asks for.
inline constexpr double kEnoughCoverage = 0.8;
// "Enough" asks the held-out error of the latest grids to be within this factor of the residual:
// the calibration predicts images it has not seen nearly as well as it fits those it has. Not
// 1: a ray fitted to k boards' points predicts a new one's with about sqrt((k + 1) / (k - 1)) times
// the residual (1.4 at k = 3; 1.0 to 2.0 seen on the synthetic pinhole's incremental residual).
inline constexpr double kEnoughHeldOutRatio = 2.0;
// ... or at most this many pixels, whatever the residual: below it a prediction is as good as a
// good detector's corners (0.03 to 0.1 px), and on very clean images the residual itself is so
// small that twice it asks for more than a detector delivers (0.034 px held-out against a 0.017 px
// residual on exact renders of a pinhole).
inline constexpr double kEnoughHeldOutFloorPx = 0.1;

struct CaptureProgress {
  uint64_t frames_seen = 0;
  uint64_t frames_failed = 0;  // damaged or unreadable frames the source reported
  int accepted = 0;
  std::map<std::string, int> rejected;  // verdict name -> frames
  double coverage_fraction = 0.0;       // of visible pixels, covered target_count times
  bool calibrator_available = false;
  int saving = 0;                    // accepted frames the writer thread has not saved yet
  int calibration_pending = 0;       // accepted frames not yet taken by the calibrator
  double calibrated_fraction = 0.0;  // of the image
  double rms_px = -1.0;              // current residual; < 0 while unknown
  // Held-out error of the latest grids posed from the calibration before their rays joined
  // (CalibrationProgress::predicted_rms_px), pixels; < 0 while unknown.
  double held_out_px = -1.0;
  std::string calibrator_state;  // the calibrator's last note, e.g. a rejected image
  PoseDiversity diversity;       // of the accepted boards (acquire/coverage.h)
  // Enough for a calibration: every diversity bar full, at least kEnoughCoverage of the visible
  // pixels covered target_count times, and the held-out error known and within
  // kEnoughHeldOutRatio of the residual or below kEnoughHeldOutFloorPx.
  bool enough = false;

  // "frames 120 | accepted 7 | coverage 43% | calibrated 31% | rms 0.21 px | held-out 0.25 px"
  std::string OneLine() const;
};

// The rule of CaptureProgress::enough, from its other fields.
[[nodiscard]] bool EnoughForCalibration(const CaptureProgress& progress);

enum class StepResult {
  kFrame,        // a frame was processed: see the decision
  kNoFrame,      // timeout, or a damaged frame skipped; call Step again
  kEndOfStream,  // the source has no more frames
  kError,        // camera lost or a write failed: the session cannot go on (see *error)
};

struct CaptureResult {
  std::string set_dir;
  int frames = 0;
  bool calibrated = false;
  std::string model_path;        // when calibrated
  std::string statistics;        // the calibration's report, when calibrated
  std::string coverage_path;     // SET_DIR/capture/coverage.png
  std::string summary_path;      // SET_DIR/capture/capture.json
  std::string calibration_note;  // why not calibrated, when not
};

class CaptureSession {
 public:
  // Starts a new captured set in `set_dir` (must not exist or be empty) for frames of `source`
  // (already started; not owned) showing `board`. `detector` may be null: the live detector for
  // the board is made (acquire/live_detector.h), its full detector in the background for a video,
  // in the foreground for independent frames. Returns null and a sentence in *error.
  static std::unique_ptr<CaptureSession> Create(FrameSource* source, const Board& board,
                                                const std::string& set_dir,
                                                const CaptureOptions& options,
                                                std::unique_ptr<Detector> detector,
                                                std::string* error);
  ~CaptureSession();

  // Pulls one frame (waiting at most options.frame_timeout), detects, decides, accepts when auto
  // acceptance is on and the frame passes. kError leaves the set valid; *error says what happened.
  StepResult Step(FrameDecision* decision, std::string* error);
  // What Step does once it has pulled `frame` from the source, for callers that pull the frames
  // themselves (the rig capture, acquire/rig_capture_session.h). kFrame, kNoFrame (an empty frame
  // or one of another size, counted as failed) or kError (a write failed).
  StepResult ProcessFrame(const Frame& frame, FrameDecision* decision, std::string* error);

  // The operator's accept key: accepts the last frame if it shows a board. False with a sentence
  // when there is nothing to accept or the write failed.
  [[nodiscard]] bool AcceptNow(std::string* error);
  // Accepts the last frame if it shows a board, recording `reason` as its accept_reason, saved as
  // `file` in the set (an image file name not in the set yet; empty: the next NNNN.png). False
  // with a sentence when there is nothing to accept or a write failed.
  [[nodiscard]] bool AcceptLast(const std::string& reason, const std::string& file,
                                std::string* error);
  // Undo: removes the last accepted frame from the set, the coverage and the calibrator.
  [[nodiscard]] bool UndoLast(std::string* error);
  // Waits until the writer thread has saved every accepted frame. False with a sentence when a
  // write failed (the set holds the frames saved before it).
  [[nodiscard]] bool WaitSaved(std::string* error);
  void SetAutoAccept(bool on);
  bool auto_accept() const;

  CaptureProgress Progress() const;
  // Null until the first frame (which fixes the image size).
  const CoverageMap* coverage() const;
  // The calibrated region, from the calibrator (empty when not available or not calibrated yet).
  ValidityMask CalibratedRegion() const;
  const cv::Mat& last_frame() const;
  const FrameDecision& last_decision() const;
  const std::string& set_dir() const;
  const Board& board() const;

  // Writes SET_DIR/capture/coverage.png (atomically; the folder kCaptureReportFolder, which set
  // readers and replays ignore): the frame-sized coverage picture of RenderCoverage.
  [[nodiscard]] bool WriteCoverageImage(std::string* error) const;
  // Writes SET_DIR/capture/capture.json (atomically): options, counts, rejections by reason.
  [[nodiscard]] bool WriteSummary(std::string* error) const;

  // Ends the capture and hands off: waits for the writer to save every accepted frame and the
  // background calibrator to take every accepted
  // frame (its region and RMS go into the summary), writes the summary and the coverage image,
  // then runs the calibration job (acquire/calibration_job.h) on the set as written and writes
  // SET_DIR/model.json: the model `raycal calibrate SET_DIR` makes of the same set. A failed
  // calibration is not an error of Finish (result->calibrated false, calibration_note says why);
  // a failed write is.
  [[nodiscard]] bool Finish(CaptureResult* result, std::string* error);
  // Finish without the calibration: the saving, the background calibrator, the summary and the
  // coverage image (result->calibrated false, calibration_note empty). For the rig capture, which
  // calibrates the cameras together.
  [[nodiscard]] bool EndCapture(CaptureResult* result, std::string* error);

 private:
  struct Impl;
  explicit CaptureSession(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The colour of a coverage count in overlays and coverage.png (BGR): 0 none, 1 red, 2 yellow,
// 3 or more green; pixels that see nothing dark grey.
cv::Vec3b CoverageColour(int count);

// What a coverage picture needs from a CoverageMap, rebuilt only when the map's generation
// changes, so that a preview blends it over every frame cheaply.
struct CoverageLayer {
  cv::Mat colour;   // CV_8UC3, CoverageColour(count) per pixel
  cv::Mat covered;  // CV_8UC1, 255 where count > 0
  cv::Mat unseen;   // CV_8UC1, 255 where the pixel never saw anything
  const CoverageMap* map = nullptr;
  uint64_t generation = 0;

  void Update(const CoverageMap& coverage);
};

// A colour picture of the coverage: each pixel CoverageColour(count), blended half over
// `frame_bgr` if given (CV_8UC3 of the map's size), else over black.
cv::Mat RenderCoverage(const CoverageLayer& layer, const cv::Mat& frame_bgr = cv::Mat());
cv::Mat RenderCoverage(const CoverageMap& coverage, const cv::Mat& frame_bgr = cv::Mat());

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_CAPTURE_SESSION_H_
