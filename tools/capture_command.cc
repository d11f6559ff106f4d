// raycal capture: the guided capture session (acquire/capture_session.h, docs/capture.md).
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "acquire/capture_session.h"
#include "acquire/capture_view.h"
#include "acquire/captured_set.h"
#include "tools/command.h"

namespace raycal {
namespace {

std::atomic<int> g_signal{0};

extern "C" void OnStopSignal(int signal) { g_signal.store(signal); }

// Installs SIGINT/SIGTERM handlers for the session's lifetime and restores the previous ones.
class StopSignals {
 public:
  StopSignals() {
    g_signal.store(0);
    struct sigaction action = {};
    action.sa_handler = OnStopSignal;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, &old_int_);
    sigaction(SIGTERM, &action, &old_term_);
  }
  ~StopSignals() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  int received() const { return g_signal.load(); }

 private:
  struct sigaction old_int_ = {};
  struct sigaction old_term_ = {};
};

// Whether `uri` replays a captured set (a folder with session.json), and the board SPEC it
// records. False with the reader's error when the replayed set cannot be read (a broken
// session.json), so that the user hears of the manifest and not of a missing --board.
bool ReplayedSet(const std::string& uri, bool* is_set, std::string* board_spec,
                 std::string* error) {
  *is_set = false;
  board_spec->clear();
  SourceUri parsed;
  if (!SourceUri::Parse(uri, &parsed).ok() || parsed.scheme != "replay") return true;
  std::error_code ec;
  if (!std::filesystem::exists(std::filesystem::path(parsed.path) / "session.json", ec))
    return true;
  CapturedSet set;
  if (!ReadCapturedSet(parsed.path, &set, error)) return false;
  *is_set = true;
  *board_spec = set.board_spec;
  return true;
}

// The one-line progress display of headless runs: rewritten in place on a terminal, a line at
// most every `every` otherwise (logs, tests).
class ProgressLine {
 public:
  explicit ProgressLine(std::chrono::milliseconds every)
      : every_(every), tty_(isatty(STDERR_FILENO)) {}
  void Show(const CaptureProgress& progress, bool force) {
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_ < every_) return;
    last_ = now;
    if (tty_)
      std::cerr << "\r\033[K" << progress.OneLine() << std::flush;
    else
      std::cerr << progress.OneLine() << "\n";
  }
  void End() {
    if (tty_) std::cerr << "\n";
  }

 private:
  std::chrono::milliseconds every_;
  bool tty_;
  std::chrono::steady_clock::time_point last_{};
};

// What the operator asked of the camera (--size ... --trigger), before it is applied.
struct CameraRequest {
  std::string size;  // "WxH", "" to leave it
  StreamConfig config;
  std::string auto_exposure;  // "", "on", "off" or "lock"
  double settle_s = 2.0;      // seconds of automatic exposure before --auto-exposure lock locks it
  std::string trigger;        // "", "software" or a hardware input line
};

// The StreamConfig of `request` for `source` (whose Controls() say which automatic modes exist);
// false with a sentence naming the option.
bool ConfigFor(const CameraRequest& request, const FrameSource& source, StreamConfig* config,
               std::string* error) {
  *config = request.config;
  if (!request.size.empty()) {
    int width = 0, height = 0;
    char x = 0, rest = 0;
    if (std::sscanf(request.size.c_str(), "%d%c%d%c", &width, &x, &height, &rest) != 3 ||
        (x != 'x' && x != 'X') || width <= 0 || height <= 0) {
      *error = "--size '" + request.size + "' is not WIDTHxHEIGHT in pixels, e.g. 1280x1024";
      return false;
    }
    config->width = width;
    config->height = height;
  }
  const std::string& mode = request.auto_exposure;
  if (mode == "on" || mode == "lock") {
    if (!std::isnan(config->exposure_us)) {
      *error = "--exposure-us fixes the exposure, --auto-exposure " + mode +
               " makes it automatic: give one of them";
      return false;
    }
    const SourceControls controls = source.Controls();
    if (!controls.exposure_us.has_auto && !controls.gain_db.has_auto) {
      *error = "--auto-exposure " + mode + ": " + source.Info().uri +
               " has neither automatic exposure nor automatic gain";
      return false;
    }
    if (controls.exposure_us.has_auto) config->exposure_us = -1.0;
    if (controls.gain_db.has_auto && std::isnan(config->gain_db)) config->gain_db = -1.0;
  }
  if (request.trigger == "software")
    config->software_trigger = true;
  else
    config->trigger_line = request.trigger;
  return true;
}

// Runs the source's automatic exposure for `settle_s`, discarding frames, then locks it.
Status SettleAndLock(FrameSource* source, double settle_s) {
  const auto until = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(settle_s));
  while (std::chrono::steady_clock::now() < until) {
    Frame frame;
    const Status status = source->NextFrame(&frame, std::chrono::milliseconds(200));
    if (status.code() == StatusCode::kDeviceLost || status.code() == StatusCode::kEndOfStream)
      return status;
  }
  return source->LockAutoExposure();
}

std::string NumberText(double value, const char* unit) {
  if (std::isnan(value)) return std::string("unknown ") + unit;
  char text[64];
  std::snprintf(text, sizeof text, "%g %s", value, unit);
  return text;
}

}  // namespace

int RunCapture(int argc, char** argv) {
  auto app = MakeApp("capture",
                     "Guided capture session: shows the live frame with the detected board, the "
                     "coverage of the image by accepted boards, the region calibrated so far and "
                     "where to put the board next; accepts still, sharp, complete and new frames "
                     "into the captured set SET_DIR; on finish (Q, Ctrl-C, or the end of a replay) "
                     "calibrates and writes SET_DIR/model.json. Details: docs/capture.md.");
  std::string uri, board_spec, set_dir;
  bool headless = false, video = false, manual = false;
  CaptureOptions options;
  app->add_option("--source", uri,
                  "frame source URI: replay:PATH[?fps=N&loop=1], v4l2:/dev/videoN, "
                  "libcamera:ID, aravis:ADDRESS")
      ->required();
  app->add_option("--board", board_spec,
                  "board SPEC, e.g. checkerboard:9x6:0.025 (default: the one a "
                  "replayed captured set records)");
  app->add_option("-o,--output", set_dir, "the captured set to create (a new or empty folder)")
      ->required();
  app->add_flag("--headless", headless,
                "no window: accept automatically, progress on stderr, "
                "SET_DIR/capture/coverage.png rewritten as the capture goes");
  // Before every source used the same live detector, --video chose it for replays.
  app->add_flag("--video", video,
                "no effect, kept for old scripts: a replay of a captured set is a sequence of "
                "independent stills, any other source a video (docs/capture.md)");
  app->add_flag("--manual", manual,
                "start with automatic acceptance off (window only; A toggles it)");
  app->add_option("--target", options.coverage.target_count,
                  "boards wanted over every pixel: 1 central, 2 non-central")
      ->check(CLI::Range(1, 3))
      ->capture_default_str();
  app->add_option("--max-blur", options.max_edge_blur_px, "largest edge blur accepted, pixels")
      ->capture_default_str();
  app->add_option("--min-points", options.coverage.min_overlap_points,
                  "points a board must share with the first grid or the calibrated region to join")
      ->capture_default_str();
  CameraRequest camera;
  app->add_option("--size", camera.size,
                  "image size WxH in pixels (a centred region on GigE cameras; default: the "
                  "camera's)");
  app->add_option("--pixel-format", camera.config.pixel_format,
                  "the camera's pixel format as its backend names it (Mono8, YUYV, R8, ...; "
                  "`raycal devices` lists them)");
  app->add_option("--fps", camera.config.frames_per_second, "frame rate, frames/s")
      ->check(CLI::PositiveNumber);
  app->add_option("--exposure-us", camera.config.exposure_us,
                  "fixed exposure time, microseconds (automatic exposure off)")
      ->check(CLI::PositiveNumber);
  app->add_option("--gain-db", camera.config.gain_db, "fixed gain, dB (automatic gain off)")
      ->check(CLI::NonNegativeNumber);
  app->add_option("--auto-exposure", camera.auto_exposure,
                  "on: automatic exposure and gain during the capture; lock: automatic for "
                  "--settle seconds, then fixed where they got to, so the set keeps one "
                  "exposure; off: fixed at the camera's current values (default: as the camera "
                  "is)")
      ->check(CLI::IsMember({"on", "off", "lock"}));
  app->add_option("--settle", camera.settle_s,
                  "seconds automatic exposure runs before --auto-exposure lock fixes it")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app->add_option("--trigger", camera.trigger,
                  "software: one frame per request, as fast as the session takes them; or a "
                  "hardware input line (e.g. Line0) whose pulses start frames");
  uint64_t max_frames = 0;
  double duration_s = 0.0;
  app->add_option("--max-frames", max_frames,
                  "end the session after this many frames (for scripted sessions)")
      ->check(CLI::PositiveNumber);
  app->add_option("--duration", duration_s, "end the session after this many seconds")
      ->check(CLI::PositiveNumber);
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  std::string error, replayed_board;
  bool replays_a_set = false;
  if (!ReplayedSet(uri, &replays_a_set, &replayed_board, &error)) return Fail("capture", error);
  if (board_spec.empty()) board_spec = replayed_board;
  if (board_spec.empty())
    return Fail("capture",
                "--board is required: the source is not a replay of a captured set that "
                "records its board");
  Board board;
  if (!ParseBoardSpec(board_spec, &board, &error)) return Fail("capture", error);

  // Everything that can fail before the first frame is checked before the set folder is made,
  // so that a failed start leaves nothing behind and the retry is not refused.
  if (std::error_code ec;
      std::filesystem::exists(set_dir, ec) &&
      (!std::filesystem::is_directory(set_dir, ec) || !std::filesystem::is_empty(set_dir, ec)))
    return Fail(
        "capture",
        "-o '" + set_dir + "' exists and is not an empty folder; give a new folder for the set");
  std::unique_ptr<FrameSource> source;
  Status status = OpenFrameSource(uri, &source);
  if (!status.ok())
    return Fail("capture", "cannot open the source " + uri + ": " + status.ToString());
  StreamConfig config;
  if (!ConfigFor(camera, *source, &config, &error)) return Fail("capture", error);
  status = source->Configure(config);
  if (status.ok()) status = source->Start();
  if (!status.ok())
    return Fail("capture", "cannot open the source " + uri + ": " + status.ToString());
  // A set keeps one exposure: "lock" lets the automatic one settle first, "off" fixes it now.
  const bool lock =
      camera.auto_exposure == "lock" ||
      (camera.auto_exposure == "off" && source->Info().exposure_mode == kExposureAuto);
  if (lock) {
    const double settle_s = camera.auto_exposure == "lock" ? camera.settle_s : 0.0;
    if (settle_s > 0.0)
      std::cerr << "raycal capture: automatic exposure settles for " << settle_s << " s\n";
    if (Status locked = SettleAndLock(source.get(), settle_s); !locked.ok())
      return Fail("capture", "cannot lock the exposure of " + uri + ": " + locked.ToString());
  }
  {
    const SourceInfo info = source->Info();
    std::cerr << "raycal capture: " << uri << " runs at " << info.width << "x" << info.height << " "
              << info.pixel_format << ", " << NumberText(info.frames_per_second, "frames/s")
              << ", exposure " << NumberText(info.exposure_us, "us")
              << (info.exposure_mode.empty() ? "" : " (" + info.exposure_mode + ")") << ", gain "
              << NumberText(info.gain_db, "dB") << "\n";
  }
  std::unique_ptr<CaptureView> view;
  if (!headless) {
    view = CaptureView::Open("raycal capture", &error);
    if (!view) return Fail("capture", error);
  }

  // A captured set's frames were accepted one by one as still shots; a recording (any other folder)
  // and a camera are videos, stillness judged by motion between frames.
  options.independent_frames = replays_a_set;
  options.auto_accept = headless || !manual;
  std::unique_ptr<CaptureSession> session =
      CaptureSession::Create(source.get(), board, set_dir, options, nullptr, &error);
  if (!session) return Fail("capture", error);

  ProgressLine progress_line(std::chrono::milliseconds(1000));
  auto last_coverage_write = std::chrono::steady_clock::now();
  int coverage_written_at = -1;
  std::string ended_by = "the source ended";
  bool failed = false;
  // The handlers end the capture loop; the calibration after it can be cut short by a second
  // Ctrl-C, which leaves the set as valid as ever.
  const auto started = std::chrono::steady_clock::now();
  for (StopSignals signals;;) {
    if (signals.received() != 0) {
      ended_by = signals.received() == SIGINT ? "interrupted (SIGINT)" : "stopped (SIGTERM)";
      break;
    }
    if (max_frames > 0 && session->Progress().frames_seen >= max_frames) {
      ended_by = "ended after --max-frames " + std::to_string(max_frames);
      break;
    }
    if (duration_s > 0.0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count() >=
            duration_s) {
      ended_by = "ended after --duration " + NumberText(duration_s, "s");
      break;
    }
    if (config.software_trigger) {
      if (Status triggered = source->Trigger(); !triggered.ok()) {
        error = "the software trigger failed (" + triggered.ToString() + ")";
        failed = true;
        break;
      }
    }
    FrameDecision decision;
    const StepResult step = session->Step(&decision, &error);
    if (step == StepResult::kEndOfStream) break;
    if (step == StepResult::kError) {
      failed = true;
      break;
    }
    if (headless) {
      const CaptureProgress progress = session->Progress();
      progress_line.Show(progress, false);
      const auto now = std::chrono::steady_clock::now();
      if (progress.accepted != coverage_written_at &&
          now - last_coverage_write > std::chrono::seconds(2)) {
        if (!session->WriteCoverageImage(&error))
          std::cerr << "raycal capture: warning: " << error << "\n";
        coverage_written_at = progress.accepted;
        last_coverage_write = now;
      }
      continue;
    }
    const ViewAction action = view->ShowAndPoll(*session, 1);
    if (action == ViewAction::kFinish) {
      ended_by = "finished by the operator";
      break;
    }
    std::string key_error;
    if (action == ViewAction::kAccept && !session->AcceptNow(&key_error))
      std::cerr << "raycal capture: " << key_error << "\n";
    if (action == ViewAction::kUndo && !session->UndoLast(&key_error))
      std::cerr << "raycal capture: " << key_error << "\n";
    if (action == ViewAction::kToggleAuto) session->SetAutoAccept(!session->auto_accept());
  }
  if (headless) {
    progress_line.Show(session->Progress(), true);
    progress_line.End();
  }
  view.reset();
  if (Status stopped = source->Stop(); !stopped.ok())
    std::cerr << "raycal capture: warning: the source did not stop cleanly (" << stopped.ToString()
              << "); the set holds every accepted frame\n";
  // Every accepted frame on disk before the set is called complete (the writer thread's queue).
  std::string save_error;
  const bool saved = session->WaitSaved(&save_error);
  const int accepted = session->Progress().accepted;
  if (!saved) {
    failed = true;
    error = error.empty() ? save_error : error + "; " + save_error;
  }
  if (failed) {
    std::cerr << "raycal capture: error: " << error << ". Calibrate it with: raycal calibrate "
              << set_dir << " -o " << set_dir << "/model.json\n";
    return 1;
  }
  std::cerr << "raycal capture: " << ended_by << "; the captured set " << set_dir
            << " is complete with " << accepted << " frames. Calibrating...\n";
  CaptureResult result;
  if (!session->Finish(&result, &error))
    return Fail("capture", error + " (the captured set " + set_dir + " is valid)");
  std::cout << "captured set: " << result.set_dir << " (" << result.frames << " frames)\n"
            << "coverage: " << result.coverage_path << "\n"
            << "summary: " << result.summary_path << "\n";
  if (!result.calibrated)
    return Fail("capture", "the calibration failed: " + result.calibration_note +
                               " (the captured set " + set_dir +
                               " is valid; add frames and run raycal calibrate)");
  std::cout << "model: " << result.model_path << "\n" << result.statistics;
  return 0;
}

}  // namespace raycal
