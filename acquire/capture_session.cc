#include "acquire/capture_session.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <thread>
#include <variant>

#include "acquire/calibration_job.h"
#include "acquire/captured_set.h"
#include "acquire/live_detector.h"
#include "calib/atomic_file.h"
#include "calib/calibrator.h"

namespace raycal {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string Format(const char* format, double a, double b = 0.0, double c = 0.0) {
  char text[200];
  std::snprintf(text, sizeof(text), format, a, b, c);
  return text;
}

double Percentile(std::vector<float>& values, double fraction) {
  if (values.empty()) return 0.0;
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(fraction * values.size()));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

// The incremental calibrator on a thread of its own: the preview queues images and undos, the
// worker applies them in order. Progress and the calibrated mask are read from the calibrator,
// which allows that concurrently with a running step. No exception leaves the worker.
class BackgroundCalibration {
 public:
  BackgroundCalibration(const Board& board, int width, int height, int cell_px)
      : calibrator_(board, width, height), cell_px_(cell_px), worker_([this] { Run(); }) {}

  ~BackgroundCalibration() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    worker_.join();
  }

  void Add(ImageMatches image) { Push(std::move(image)); }
  void RemoveLast() { Push(Undo{}); }

  int pending() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(queue_.size()) + (busy_ ? 1 : 0);
  }

  CalibrationProgress Progress() const { return calibrator_.Progress(); }

  ValidityMask Mask(int width, int height) const {
    ValidityMask mask;
    mask.cell_px = cell_px_;
    mask.cols = (width + cell_px_ - 1) / cell_px_;
    mask.rows = (height + cell_px_ - 1) / cell_px_;
    mask.cells = calibrator_.CalibratedMask(cell_px_);
    if (mask.cells.size() != static_cast<size_t>(mask.cols) * mask.rows) mask.cells.clear();
    return mask;
  }

  // Waits until the worker has taken every queued image and undo. False with its error when a
  // step threw.
  bool WaitIdle(std::string* error) {
    std::unique_lock<std::mutex> lock(mutex_);
    idle_.wait(lock, [this] { return queue_.empty() && !busy_; });
    if (!worker_error_.empty()) {
      *error = worker_error_;
      return false;
    }
    return true;
  }

 private:
  struct Undo {};
  using Task = std::variant<ImageMatches, Undo>;

  void Push(Task task) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.push_back(std::move(task));
    }
    wake_.notify_all();
  }

  void Run() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      wake_.wait(lock, [this] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      Task task = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
      lock.unlock();
      try {
        if (auto* image = std::get_if<ImageMatches>(&task))
          calibrator_.AddImage(*image);
        else
          calibrator_.RemoveLastImage();
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> relock(mutex_);
        worker_error_ = std::string("the background calibration failed: ") + e.what();
      }
      lock.lock();
      busy_ = false;
      idle_.notify_all();
    }
  }

  IncrementalCalibrator calibrator_;
  const int cell_px_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::deque<Task> queue_;
  bool busy_ = false;
  bool stop_ = false;
  std::string worker_error_;
  std::thread worker_;  // last: starts once everything above exists
};

// The captured set's writer on a thread of its own, so that the preview never waits for the
// disk: the preview queues each accepted frame (Add returns at once); the worker re-detects it at
// full accuracy when given a full detector (the preview's detection is the live one), writes it
// (CapturedSetWriter::AddFrame: PNG, fsync, manifest), then hands its detection to the background
// calibration. Drain() waits until every queued frame is on disk; the destructor drains as well,
// so an ordinary end loses nothing accepted. After a failed write nothing more is written, and the
// error is reported by Failed() and Drain(). No exception leaves the worker.
class SetWriterThread {
 public:
  SetWriterThread(std::unique_ptr<CapturedSetWriter> writer,
                  std::unique_ptr<Detector> full_detector, const Board& board)
      : writer_(std::move(writer)),
        full_detector_(std::move(full_detector)),
        board_(board),
        worker_([this] { Run(); }) {}

  ~SetWriterThread() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    worker_.join();  // the worker empties the queue before it ends
  }

  // Where written frames go next: their detections join the calibration in set order.
  void SetCalibration(BackgroundCalibration* calibration) {
    std::lock_guard<std::mutex> lock(mutex_);
    calibration_ = calibration;
  }

  void Add(cv::Mat image, FrameRecord record) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.push_back({std::move(image), std::move(record)});
    }
    wake_.notify_all();
  }

  // Waits until every queued frame is written. False with the write error after a failure.
  bool Drain(std::string* error) {
    std::unique_lock<std::mutex> lock(mutex_);
    idle_.wait(lock, [this] { return queue_.empty() && !busy_; });
    if (error_.empty()) return true;
    *error = error_;
    return false;
  }

  bool Failed(std::string* error) const {
    std::lock_guard<std::mutex> lock(mutex_);
    if (error_.empty()) return false;
    *error = error_;
    return true;
  }

  int written() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(files_.size());
  }
  int pending() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(queue_.size()) + (busy_ ? 1 : 0);
  }
  // The written frames' files, in set order.
  std::vector<std::string> files() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return files_;
  }

  // Undo: drains, then removes the last frame from the set.
  bool RemoveLast(std::string* error) {
    if (!Drain(error)) return false;
    if (!writer_->RemoveLastFrame(error)) return false;
    std::lock_guard<std::mutex> lock(mutex_);
    files_.pop_back();
    return true;
  }

 private:
  struct Job {
    cv::Mat image;
    FrameRecord record;
  };

  // Off the lock: re-detects and writes one frame. False with a sentence.
  bool Write(Job& job, std::optional<ImageMatches>* matches, std::string* error) {
    FrameRecord& record = job.record;
    if (full_detector_ && record.detection.has_value()) {
      Detection full;
      std::string detect_error;
      bool found = false;
      try {
        // Around the live detection: the full detector's result at a fraction of its cost.
        found = DetectNear(*full_detector_, board_, job.image, *record.detection, &full,
                           &detect_error) &&
                full.found();
      } catch (const std::exception&) {
        found = false;
      }
      if (found)
        record.detection = std::move(full);
      else
        record.accept_reason += " (the full detector found no board; the live detection is kept)";
    }
    if (!writer_->AddFrame(job.image, record, error)) return false;
    const FrameRecord& written = writer_->set().frames.back();
    if (written.detection) *matches = ToImageMatches(board_, *written.detection, written.file);
    return true;
  }

  void Run() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      wake_.wait(lock, [this] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping, and every frame is written
      Job job = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
      const bool failed_before = !error_.empty();
      lock.unlock();
      std::optional<ImageMatches> matches;
      std::string write_error;
      bool ok = false;
      if (!failed_before) {
        try {
          ok = Write(job, &matches, &write_error);
        } catch (const std::exception& e) {
          write_error = std::string("the frame writer failed: ") + e.what();
        }
      }
      lock.lock();
      if (ok) {
        files_.push_back(writer_->set().frames.back().file);
        if (calibration_ != nullptr && matches) calibration_->Add(std::move(*matches));
      } else if (!failed_before) {
        error_ = write_error;
      }
      busy_ = false;
      idle_.notify_all();
    }
  }

  const std::unique_ptr<CapturedSetWriter> writer_;  // the worker's, and the preview's when idle
  const std::unique_ptr<Detector> full_detector_;    // the worker's; null: keep the detection
  const Board board_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::deque<Job> queue_;
  std::vector<std::string> files_;
  BackgroundCalibration* calibration_ = nullptr;
  bool busy_ = false;
  bool stop_ = false;
  std::string error_;
  std::thread worker_;  // last: starts once everything above exists
};

}  // namespace

bool CaptureOptions::IsValid(std::string* error) const {
  if (!coverage.IsValid(error)) return false;
  if (still_frames < 1 || !(still_px >= 0.0)) {
    *error = "still_frames must be at least 1 and still_px at least 0";
    return false;
  }
  if (!(min_detected_fraction > 0.0 && min_detected_fraction <= 1.0)) {
    *error = "min_detected_fraction must be in (0, 1]";
    return false;
  }
  if (!(max_edge_blur_px > 0.0) || calibrated_cell_px < 1 || frame_timeout.count() <= 0) {
    *error = "max_edge_blur_px, calibrated_cell_px and frame_timeout must be positive";
    return false;
  }
  return true;
}

double EdgeBlurPx(const cv::Mat& image, const BoardRegion& region) {
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  if (region.empty()) return kInfinity;
  cv::Mat grey = image(region.box);
  if (grey.channels() == 3) cv::cvtColor(grey, grey, cv::COLOR_BGR2GRAY);
  cv::Mat intensity, du, dv;
  grey.convertTo(intensity, CV_32F);
  // Sobel / 8: the central difference per pixel, smoothed across.
  cv::Sobel(intensity, du, CV_32F, 1, 0, 3, 1.0 / 8.0);
  cv::Sobel(intensity, dv, CV_32F, 0, 1, 3, 1.0 / 8.0);
  std::vector<float> levels, gradients;
  levels.reserve(region.area_px);
  gradients.reserve(region.area_px);
  for (int v = 0; v < intensity.rows; ++v) {
    const uint8_t* inside = region.mask.ptr<uint8_t>(v);
    const float* level = intensity.ptr<float>(v);
    const float* gu = du.ptr<float>(v);
    const float* gv = dv.ptr<float>(v);
    for (int u = 0; u < intensity.cols; ++u) {
      if (!inside[u]) continue;
      levels.push_back(level[u]);
      gradients.push_back(std::sqrt(gu[u] * gu[u] + gv[u] * gv[u]));
    }
  }
  const double contrast = Percentile(levels, 0.98) - Percentile(levels, 0.02);
  const double peak = Percentile(gradients, 0.99);
  if (!(peak > 0.0) || !(contrast > 0.0)) return kInfinity;
  return contrast / (std::sqrt(2.0 * kPi) * peak);
}

double MaxPointMotionPx(const Detection& a, const Detection& b, int* common) {
  *common = 0;
  double motion = 0.0;
  auto i = a.points.begin();
  auto j = b.points.begin();
  while (i != a.points.end() && j != b.points.end()) {
    if (i->point_id < j->point_id) {
      ++i;
    } else if (j->point_id < i->point_id) {
      ++j;
    } else {
      motion = std::max(motion, (i->pixel - j->pixel).norm());
      ++*common;
      ++i;
      ++j;
    }
  }
  return *common > 0 ? motion : std::numeric_limits<double>::infinity();
}

const char* FrameVerdictName(FrameVerdict verdict) {
  switch (verdict) {
    case FrameVerdict::kAccepted:
      return "accepted";
    case FrameVerdict::kNoBoard:
      return "no board";
    case FrameVerdict::kIncomplete:
      return "incomplete";
    case FrameVerdict::kMoving:
      return "moving";
    case FrameVerdict::kBlurred:
      return "blurred";
    case FrameVerdict::kNotNew:
      return "not new";
    case FrameVerdict::kAcceptable:
      return "acceptable";
  }
  return "unknown";
}

bool EnoughForCalibration(const CaptureProgress& progress) {
  return progress.diversity.full() && progress.coverage_fraction >= kEnoughCoverage &&
         progress.rms_px > 0.0 && progress.held_out_px >= 0.0 &&
         progress.held_out_px <=
             std::max(kEnoughHeldOutRatio * progress.rms_px, kEnoughHeldOutFloorPx);
}

std::string CaptureProgress::OneLine() const {
  std::string line = "frames " + std::to_string(frames_seen) + " | accepted " +
                     std::to_string(accepted) +
                     Format(" | coverage %.0f%%", 100.0 * coverage_fraction);
  if (saving > 0) line += " | saving " + std::to_string(saving);
  if (!calibrator_available) return line + " | calibration not available";
  line += Format(" | calibrated %.0f%%", 100.0 * calibrated_fraction);
  line += rms_px >= 0.0 ? Format(" | rms %.2f px", rms_px) : std::string(" | rms -");
  if (held_out_px >= 0.0) line += Format(" | held-out %.2f px", held_out_px);
  if (calibration_pending > 0) line += " | calibrating " + std::to_string(calibration_pending);
  return line;
}

cv::Vec3b CoverageColour(int count) {
  switch (count) {
    case 0:
      return {0, 0, 0};
    case 1:
      return {40, 40, 230};  // red
    case 2:
      return {0, 220, 240};  // yellow
    default:
      return {60, 200, 40};  // green
  }
}

void CoverageLayer::Update(const CoverageMap& coverage) {
  if (map == &coverage && generation == coverage.generation() && !colour.empty()) return;
  cv::Mat counts8;
  coverage.counts().convertTo(counts8, CV_8U);  // saturates: 3 or more look the same anyway
  cv::Mat lut(1, 256, CV_8UC3);
  for (int i = 0; i < 256; ++i) lut.at<cv::Vec3b>(i) = CoverageColour(i);
  cv::cvtColor(counts8, colour, cv::COLOR_GRAY2BGR);
  cv::LUT(colour, lut, colour);
  covered = counts8 > 0;
  unseen = coverage.visible() == 0;
  map = &coverage;
  generation = coverage.generation();
}

cv::Mat RenderCoverage(const CoverageLayer& layer, const cv::Mat& frame_bgr) {
  cv::Mat picture;
  if (frame_bgr.empty()) {
    picture = layer.colour.clone();
  } else {
    picture = frame_bgr.clone();
    cv::Mat blended;
    cv::addWeighted(frame_bgr, 0.5, layer.colour, 0.5, 0.0, blended);
    blended.copyTo(picture, layer.covered);
  }
  picture.setTo(cv::Scalar(60, 60, 60), layer.unseen);
  return picture;
}

cv::Mat RenderCoverage(const CoverageMap& coverage, const cv::Mat& frame_bgr) {
  CoverageLayer layer;
  layer.Update(coverage);
  return RenderCoverage(layer, frame_bgr);
}

constexpr char kCoverageImageName[] = "coverage.png";
constexpr char kSummaryName[] = "capture.json";

std::string ReportPath(const std::string& set_dir, const char* name) {
  return set_dir + "/" + kCaptureReportFolder + "/" + name;
}

bool MakeReportFolder(const std::string& set_dir, std::string* error) {
  const std::string folder = set_dir + "/" + kCaptureReportFolder;
  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) {
    *error = "cannot create the folder '" + folder + "': " + ec.message();
    return false;
  }
  return true;
}

struct CaptureSession::Impl {
  FrameSource* source = nullptr;
  Board board;
  CaptureOptions options;
  std::unique_ptr<Detector> detector;
  std::string set_dir;
  std::optional<CoverageMap> coverage;
  // Declared before the writer, which feeds it until the writer's destructor has drained.
  std::unique_ptr<BackgroundCalibration> calibration;
  std::unique_ptr<SetWriterThread> writer;
  cv::Mat frame;
  int64_t frame_timestamp_ns = 0;
  FrameDecision decision;
  Detection previous;
  int still_run = 0;
  CaptureProgress counts;  // frames, accepted, rejected; the rest is filled by Progress()
  bool auto_accept = true;
  bool finished = false;
  std::string background_error;  // the background calibrator's, found by EndCapture

  ValidityMask CalibratedMask() const {
    return calibration ? calibration->Mask(coverage->width(), coverage->height()) : ValidityMask();
  }
  bool Decide(FrameDecision* out);
  void Accept(const std::string& reason, const std::string& file);
  // "the captured set DIR is valid and holds the N frames saved so far"
  std::string SetState() const {
    return "the captured set " + set_dir + " is valid and holds the " +
           std::to_string(writer->written()) + " frames saved so far";
  }
  // True with the sentence after a failed write: the session cannot go on.
  bool WriteFailed(std::string* error) const {
    std::string write_error;
    if (!writer->Failed(&write_error)) return false;
    *error = "could not save a frame (" + write_error + "); " + SetState();
    return true;
  }
};

std::unique_ptr<CaptureSession> CaptureSession::Create(FrameSource* source, const Board& board,
                                                       const std::string& set_dir,
                                                       const CaptureOptions& options,
                                                       std::unique_ptr<Detector> detector,
                                                       std::string* error) {
  if (!options.IsValid(error)) return nullptr;
  auto impl = std::make_unique<Impl>();
  impl->source = source;
  impl->board = board;
  impl->options = options;
  impl->auto_accept = options.auto_accept;
  impl->detector = std::move(detector);
  if (!impl->detector) {
    // One live path for every source (acquire/live_detector.h); independent stills have no frame
    // rate to keep, so the full detector runs in the foreground where the live search misses.
    DetectorOptions detector_options;
    detector_options.live = true;
    detector_options.background = !options.independent_frames;
    impl->detector = MakeDetector(board, detector_options, error);
    if (!impl->detector) return nullptr;
  }
  // Live detections of accepted frames (every source's, stills' too) are replaced by full-accuracy
  // ones before they are stored.
  std::unique_ptr<Detector> full_detector = MakeDetector(board, DetectorOptions(), error);
  if (!full_detector) return nullptr;
  std::unique_ptr<CapturedSetWriter> writer =
      CapturedSetWriter::Create(set_dir, source->Info(), board.ToSpec(), error);
  if (!writer) return nullptr;
  impl->set_dir = writer->set().dir;
  impl->writer =
      std::make_unique<SetWriterThread>(std::move(writer), std::move(full_detector), board);
  return std::unique_ptr<CaptureSession>(new CaptureSession(std::move(impl)));
}

CaptureSession::CaptureSession(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CaptureSession::~CaptureSession() = default;

StepResult CaptureSession::Step(FrameDecision* decision, std::string* error) {
  Impl& s = *impl_;
  if (s.WriteFailed(error)) return StepResult::kError;
  std::string write_error;
  Frame frame;
  const Status status = s.source->NextFrame(&frame, s.options.frame_timeout);
  switch (status.code()) {
    case StatusCode::kOk:
      break;
    case StatusCode::kTimeout:
      return StepResult::kNoFrame;
    case StatusCode::kIncompleteFrame:
    case StatusCode::kIoError:
      // A damaged frame (lost packets, an unreadable file in a replay): the stream goes on.
      ++s.counts.frames_failed;
      return StepResult::kNoFrame;
    case StatusCode::kEndOfStream:
      return StepResult::kEndOfStream;
    default:
      // The session ends here: what was accepted is saved first, so that the count is final.
      (void)s.writer->Drain(&write_error);
      *error = (status.code() == StatusCode::kDeviceLost ? "the camera was lost ("
                                                         : "the source failed (") +
               status.ToString() + "); " + s.SetState();
      return StepResult::kError;
  }
  return ProcessFrame(frame, decision, error);
}

StepResult CaptureSession::ProcessFrame(const Frame& frame, FrameDecision* decision,
                                        std::string* error) {
  Impl& s = *impl_;
  if (s.WriteFailed(error)) return StepResult::kError;
  if (frame.image.empty()) {
    ++s.counts.frames_failed;
    return StepResult::kNoFrame;
  }
  if (!s.coverage) {
    s.coverage.emplace(s.board, frame.image.cols, frame.image.rows, s.options.coverage);
    s.calibration = std::make_unique<BackgroundCalibration>(
        s.board, frame.image.cols, frame.image.rows, s.options.calibrated_cell_px);
    s.writer->SetCalibration(s.calibration.get());
  }
  if (frame.image.cols != s.coverage->width() || frame.image.rows != s.coverage->height()) {
    ++s.counts.frames_failed;
    return StepResult::kNoFrame;
  }
  s.frame = frame.image;
  s.frame_timestamp_ns = frame.timestamp_ns;
  s.coverage->NoteVisible(s.frame);
  std::string detect_error;
  FrameDecision& d = s.decision;
  d = FrameDecision();
  d.frame = s.counts.frames_seen++;
  if (!s.detector->Detect(s.frame, &d.detection, &detect_error)) {
    d.reason = "detection failed: " + detect_error;
    d.detection = Detection();
  }
  const bool acceptable = s.Decide(&d);
  if (acceptable && s.auto_accept) {
    s.Accept("auto: " + d.reason, "");
  } else {
    ++s.counts.rejected[FrameVerdictName(d.verdict)];
  }
  *decision = d;
  return StepResult::kFrame;
}

bool CaptureSession::Impl::Decide(FrameDecision* d) {
  const Detection previous_detection = std::move(previous);
  previous = d->detection;
  if (!d->detection.found()) {
    still_run = 0;
    d->verdict = FrameVerdict::kNoBoard;
    if (d->reason.empty()) d->reason = "no board in view";
    return false;
  }
  d->coverage = coverage->Evaluate(d->detection, CalibratedMask());
  const int points = static_cast<int>(d->detection.points.size());
  const int wanted = static_cast<int>(std::ceil(options.min_detected_fraction * board.NumPoints()));
  const std::string counted =
      std::to_string(points) + "/" + std::to_string(board.NumPoints()) + " points";
  if (d->coverage.region.empty() || points < wanted) {
    still_run = 0;
    d->verdict = FrameVerdict::kIncomplete;
    d->reason = "incomplete (" + counted + ", needs " + std::to_string(wanted) + ")";
    return false;
  }
  int common = 0;
  const double motion = MaxPointMotionPx(previous_detection, d->detection, &common);
  still_run = (2 * common >= points && motion <= options.still_px) ? still_run + 1 : 0;
  d->still = options.independent_frames || still_run + 1 >= options.still_frames;
  if (!d->still) {
    d->verdict = FrameVerdict::kMoving;
    d->reason = std::isfinite(motion) ? Format("moving (%.1f px since the last frame)", motion)
                                      : std::string("moving (board just appeared)");
    return false;
  }
  d->edge_blur_px = EdgeBlurPx(frame, d->coverage.region);
  if (!(d->edge_blur_px <= options.max_edge_blur_px)) {
    d->verdict = FrameVerdict::kBlurred;
    d->reason =
        Format("blurred (edge blur %.1f px > %.1f px)", d->edge_blur_px, options.max_edge_blur_px);
    return false;
  }
  if (!d->coverage.is_new) {
    d->verdict = FrameVerdict::kNotNew;
    d->reason = d->coverage.novelty;
    return false;
  }
  const CandidateCoverage& c = d->coverage;
  std::string joins;
  if (c.against.empty())
    joins = "first grid";
  else
    joins = std::string(c.joinable ? "joins: " : "not joinable yet: ") +
            std::to_string(c.overlap_points) + " points on the " + c.against;
  d->verdict = FrameVerdict::kAcceptable;
  d->reason = std::string(options.independent_frames ? "still shot" : "still") +
              Format(", sharp (edge blur %.1f px), ", d->edge_blur_px) + counted + ", " +
              c.novelty + Format(", tilt %.0f deg", c.pose.tilt_rad * 180.0 / kPi) + "; " + joins;
  return true;
}

void CaptureSession::Impl::Accept(const std::string& reason, const std::string& file) {
  FrameRecord record;
  record.file = file;
  record.timestamp_ns = frame_timestamp_ns;
  record.accept_reason = reason;
  record.detection = decision.detection;
  // The writer thread re-detects, saves and feeds the calibrator; the coverage guides at once.
  writer->Add(frame, std::move(record));
  coverage->Add(decision.detection);
  decision.verdict = FrameVerdict::kAccepted;
  decision.accepted_index = counts.accepted;
  decision.reason = reason;
  ++counts.accepted;
}

bool CaptureSession::AcceptNow(std::string* error) {
  const FrameDecision& d = impl_->decision;
  // The operator overrides the rules; the verdict they overrode is kept in the reason.
  const std::string rule = d.verdict == FrameVerdict::kAcceptable ? std::string("passes every rule")
                                                                  : FrameVerdictName(d.verdict);
  return AcceptLast("key: " + rule + " (" + d.reason + ")", "", error);
}

bool CaptureSession::AcceptLast(const std::string& reason, const std::string& file,
                                std::string* error) {
  Impl& s = *impl_;
  FrameDecision& d = s.decision;
  if (s.frame.empty() || !d.detection.found() || d.coverage.region.empty()) {
    *error = "there is no board in view to accept";
    return false;
  }
  if (d.verdict == FrameVerdict::kAccepted) {
    *error = "this frame is already accepted";
    return false;
  }
  const FrameVerdict overridden = d.verdict;
  if (s.writer->Failed(error)) return false;
  s.Accept(reason, file);
  // The frame was counted as rejected when Step decided about it.
  auto counted = s.counts.rejected.find(FrameVerdictName(overridden));
  if (counted != s.counts.rejected.end() && --counted->second == 0)
    s.counts.rejected.erase(counted);
  return true;
}

bool CaptureSession::UndoLast(std::string* error) {
  Impl& s = *impl_;
  if (s.counts.accepted == 0) {
    *error = "there is no accepted frame to undo";
    return false;
  }
  // Waits for the frame's write (undo is rare; the preview may stall for it).
  if (!s.writer->RemoveLast(error)) return false;
  s.coverage->RemoveLast();
  s.calibration->RemoveLast();
  --s.counts.accepted;
  if (s.decision.verdict == FrameVerdict::kAccepted &&
      s.decision.accepted_index == s.counts.accepted)
    s.decision.verdict = FrameVerdict::kAcceptable;
  return true;
}

bool CaptureSession::WaitSaved(std::string* error) {
  Impl& s = *impl_;
  std::string write_error;
  if (s.writer->Drain(&write_error)) return true;
  *error = "could not save a frame (" + write_error + "); " + s.SetState();
  return false;
}

void CaptureSession::SetAutoAccept(bool on) { impl_->auto_accept = on; }
bool CaptureSession::auto_accept() const { return impl_->auto_accept; }

CaptureProgress CaptureSession::Progress() const {
  const Impl& s = *impl_;
  CaptureProgress progress = s.counts;
  progress.saving = s.writer->pending();
  if (!s.coverage) return progress;
  progress.coverage_fraction = s.coverage->CoveredFraction(s.options.coverage.target_count);
  progress.calibrator_available = true;
  progress.calibration_pending = s.calibration->pending();
  const CalibrationProgress calibration = s.calibration->Progress();
  progress.calibrated_fraction = calibration.calibrated_fraction;
  progress.rms_px = calibration.initialized ? calibration.rms_px : -1.0;
  progress.calibrator_state = calibration.message;
  progress.diversity = s.coverage->Diversity();
  progress.held_out_px = calibration.initialized ? calibration.predicted_rms_px : -1.0;
  progress.enough = EnoughForCalibration(progress);
  return progress;
}

const CoverageMap* CaptureSession::coverage() const {
  return impl_->coverage ? &*impl_->coverage : nullptr;
}
ValidityMask CaptureSession::CalibratedRegion() const { return impl_->CalibratedMask(); }
const cv::Mat& CaptureSession::last_frame() const { return impl_->frame; }
const FrameDecision& CaptureSession::last_decision() const { return impl_->decision; }
const std::string& CaptureSession::set_dir() const { return impl_->set_dir; }
const Board& CaptureSession::board() const { return impl_->board; }

bool CaptureSession::WriteCoverageImage(std::string* error) const {
  const Impl& s = *impl_;
  if (!s.coverage) return true;  // no frame seen: nothing to draw
  std::vector<uint8_t> png;
  if (!cv::imencode(".png", RenderCoverage(*s.coverage), png)) {
    *error = "could not encode the coverage image";
    return false;
  }
  return MakeReportFolder(s.set_dir, error) &&
         WriteFileAtomically(
             ReportPath(s.set_dir, kCoverageImageName),
             std::string_view(reinterpret_cast<const char*>(png.data()), png.size()), error);
}

bool CaptureSession::WriteSummary(std::string* error) const {
  const Impl& s = *impl_;
  const CaptureProgress progress = Progress();
  nlohmann::json summary = {
      {"format", "raycal-capture-summary"},
      {"version", 1},
      {"board", s.board.ToSpec()},
      {"frames_seen", progress.frames_seen},
      {"frames_failed", progress.frames_failed},
      {"accepted", progress.accepted},
      {"rejected", progress.rejected},
      {"coverage_fraction", progress.coverage_fraction},
      {"target_count", s.options.coverage.target_count},
      {"calibrated_fraction", progress.calibrated_fraction},
      {"rules",
       {{"independent_frames", s.options.independent_frames},
        {"still_frames", s.options.still_frames},
        {"still_px", s.options.still_px},
        {"min_detected_fraction", s.options.min_detected_fraction},
        {"max_edge_blur_px", s.options.max_edge_blur_px},
        {"min_new_coverage", s.options.coverage.min_new_coverage},
        {"min_new_angle_deg", s.options.coverage.min_new_angle_rad * 180.0 / kPi},
        {"min_new_scale_ratio", s.options.coverage.min_new_scale_ratio},
        {"min_overlap_points", s.options.coverage.min_overlap_points}}}};
  nlohmann::json boards = nlohmann::json::array();
  const std::vector<std::string> files = s.writer->files();
  for (size_t i = 0; s.coverage && i < s.coverage->boards().size() && i < files.size(); ++i) {
    const AcceptedBoard& board = s.coverage->boards()[i];
    boards.push_back({{"file", files[i]},
                      {"region_px", board.region.area_px},
                      {"tilt_deg", board.pose.tilt_rad * 180.0 / kPi},
                      {"tilt_azimuth_deg", board.pose.tilt_azimuth_rad * 180.0 / kPi},
                      {"pixels_per_metre", board.pose.pixels_per_metre}});
  }
  summary["boards"] = boards;
  if (progress.rms_px >= 0.0) summary["rms_px"] = progress.rms_px;
  if (progress.held_out_px >= 0.0) summary["held_out_px"] = progress.held_out_px;
  return MakeReportFolder(s.set_dir, error) &&
         WriteFileAtomically(ReportPath(s.set_dir, kSummaryName), summary.dump(2) + "\n", error);
}

bool CaptureSession::EndCapture(CaptureResult* result, std::string* error) {
  Impl& s = *impl_;
  *result = CaptureResult();
  // Every accepted frame is saved first.
  if (!WaitSaved(error)) return false;
  result->set_dir = s.set_dir;
  result->frames = s.writer->written();
  result->coverage_path = ReportPath(s.set_dir, kCoverageImageName);
  result->summary_path = ReportPath(s.set_dir, kSummaryName);
  // The summary records the background calibration once it has taken every accepted frame.
  std::string background_error;
  if (s.calibration && !s.calibration->WaitIdle(&background_error))
    s.background_error = background_error;
  return WriteCoverageImage(error) && WriteSummary(error);
}

bool CaptureSession::Finish(CaptureResult* result, std::string* error) {
  Impl& s = *impl_;
  if (!EndCapture(result, error)) return false;
  const bool background_ok = s.background_error.empty();
  const std::string& background_error = s.background_error;
  if (!s.calibration || result->frames == 0) {
    result->calibration_note = "no frame was accepted, so there is nothing to calibrate";
    return true;
  }
  // The background calibrator is the live preview of the calibration; the model is the
  // calibration job's on the set as written (acquire/calibration_job.h), the same model
  // `raycal calibrate SET_DIR` makes of it.
  std::string calibration_error;
  CalibrationInput input;
  input.set_dir = result->set_dir;
  CalibrationJob job;
  CalibrationOutcome outcome;
  if (!job.Open(input, &calibration_error) || !job.Detect(nullptr, &calibration_error) ||
      !job.Calibrate(CalibrationJobOptions(), &outcome, &calibration_error)) {
    result->calibration_note = calibration_error;
    if (!background_ok) result->calibration_note += " (and " + background_error + ")";
    return true;
  }
  result->statistics = outcome.statistics.Table();
  result->model_path = result->set_dir + "/model.json";
  if (!WriteModelFile(result->model_path, outcome, error)) return false;
  result->calibrated = true;
  return true;
}

}  // namespace raycal
