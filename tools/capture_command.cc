// raycal capture: the guided capture session (acquire/capture_session.h, docs/capture.md).
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "acquire/capture_session.h"
#include "acquire/capture_view.h"
#include "acquire/captured_set.h"
#include "acquire/rig_capture_session.h"
#include "acquire/rig_capture_view.h"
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
  void Show(const std::string& line, bool force) {
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_ < every_) return;
    last_ = now;
    if (tty_)
      std::cerr << "\r\033[K" << line << std::flush;
    else
      std::cerr << line << "\n";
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

// A validator of camera settings: VALUE, or NAME=VALUE with `check` applied to the VALUE.
CLI::Validator PerCamera(const CLI::Validator& check) {
  return CLI::Validator(
      [check](std::string& input) {
        const size_t equals = input.find('=');
        std::string value = equals == std::string::npos ? input : input.substr(equals + 1);
        if (equals == 0) return "'" + input + "' has no camera name before '='";
        const std::string problem = check(value);
        return problem.empty() || equals == std::string::npos ? problem
                                                              : "'" + input + "': " + problem;
      },
      check.get_description(), "");
}

double Number(const std::string& text) { return std::strtod(text.c_str(), nullptr); }

// A number above `floor` (or at it, when `inclusive`), for the validators of the camera settings.
CLI::Validator NumberAbove(double floor, bool inclusive, const std::string& name) {
  return CLI::Validator(
      [=](std::string& text) {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        const bool number = !text.empty() && *end == '\0' && std::isfinite(value);
        if (number && (inclusive ? value >= floor : value > floor)) return std::string();
        return "'" + text + "' is not a " + (inclusive ? "non-negative" : "positive") + " number";
      },
      name, "");
}

// How each camera setting goes into a CameraRequest (its value checked by the option's validator).
struct CameraSetting {
  const char* option;
  void (*apply)(const std::string& value, CameraRequest* request);
};
const CameraSetting kCameraSettings[] = {
    {"--size", [](const std::string& v, CameraRequest* r) { r->size = v; }},
    {"--pixel-format", [](const std::string& v, CameraRequest* r) { r->config.pixel_format = v; }},
    {"--fps",
     [](const std::string& v, CameraRequest* r) { r->config.frames_per_second = Number(v); }},
    {"--exposure-us",
     [](const std::string& v, CameraRequest* r) { r->config.exposure_us = Number(v); }},
    {"--gain-db", [](const std::string& v, CameraRequest* r) { r->config.gain_db = Number(v); }},
    {"--auto-exposure", [](const std::string& v, CameraRequest* r) { r->auto_exposure = v; }},
    {"--settle", [](const std::string& v, CameraRequest* r) { r->settle_s = Number(v); }},
    {"--trigger", [](const std::string& v, CameraRequest* r) { r->trigger = v; }},
};

// Each camera's request from the settings `given` (option -> values): a VALUE applies to every
// camera, then a NAME=VALUE to the camera `names` calls NAME (empty `names`: one camera, which
// takes no NAME=). False with a sentence for an unknown name or a setting given twice.
bool RequestsFor(const std::map<std::string, std::vector<std::string>>& given,
                 const std::vector<std::string>& names, size_t cameras,
                 std::vector<CameraRequest>* requests, std::string* error) {
  requests->assign(cameras, CameraRequest());
  for (const CameraSetting& setting : kCameraSettings) {
    const auto found = given.find(setting.option);
    if (found == given.end()) continue;
    const std::string option = setting.option;
    std::optional<std::string> for_all;
    std::map<size_t, std::string> for_one;  // camera -> value
    for (const std::string& input : found->second) {
      const size_t equals = input.find('=');
      if (equals == std::string::npos) {
        if (for_all) {
          *error = option + " is given twice for every camera ('" + *for_all + "' and '" + input +
                   "'); give it once" + (names.empty() ? "" : ", and NAME=VALUE for one camera");
          return false;
        }
        for_all = input;
        continue;
      }
      const std::string name = input.substr(0, equals);
      if (names.empty()) {
        *error = option + " '" + input +
                 "' names a camera of a rig; with one --source give the value alone";
        return false;
      }
      const auto camera = std::find(names.begin(), names.end(), name);
      if (camera == names.end()) {
        std::string known;
        for (const std::string& n : names) known += (known.empty() ? "" : ", ") + n;
        *error = option + " '" + input + "' names no camera of the rig (they are " + known +
                 "; --name names them)";
        return false;
      }
      const size_t c = static_cast<size_t>(camera - names.begin());
      if (for_one.count(c)) {
        *error = option + " is given twice for camera '" + name + "' ('" + for_one[c] + "' and '" +
                 input + "'); give it once";
        return false;
      }
      for_one[c] = input.substr(equals + 1);
    }
    for (size_t c = 0; c < cameras; ++c) {
      const auto own = for_one.find(c);
      if (own != for_one.end())
        setting.apply(own->second, &(*requests)[c]);
      else if (for_all)
        setting.apply(*for_all, &(*requests)[c]);
    }
  }
  return true;
}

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

// Opens, configures and starts the source of `uri` (the rig's `camera`, "" for one camera) as
// `request` asks (letting an automatic exposure settle and locking it when asked), takes a live
// camera's first frame (waiting at most 1 s) and prints what it runs at. False with a sentence.
bool StartSource(const std::string& uri, const std::string& camera, const CameraRequest& request,
                 std::unique_ptr<FrameSource>* source, StreamConfig* config, std::string* error) {
  Status status = OpenFrameSource(uri, source);
  if (!status.ok()) {
    *error = "cannot open the source " + uri + ": " + status.ToString();
    return false;
  }
  if (!ConfigFor(request, **source, config, error)) return false;
  status = (*source)->Configure(*config);
  if (status.ok()) status = (*source)->Start();
  if (!status.ok()) {
    *error = "cannot open the source " + uri + ": " + status.ToString();
    return false;
  }
  // A set keeps one exposure: "lock" lets the automatic one settle first, "off" fixes it now.
  const bool lock =
      request.auto_exposure == "lock" ||
      (request.auto_exposure == "off" && (*source)->Info().exposure_mode == kExposureAuto);
  if (lock) {
    const double settle_s = request.auto_exposure == "lock" ? request.settle_s : 0.0;
    if (settle_s > 0.0)
      std::cerr << "raycal capture: automatic exposure of " << uri << " settles for " << settle_s
                << " s\n";
    if (Status locked = SettleAndLock(source->get(), settle_s); !locked.ok()) {
      *error = "cannot lock the exposure of " + uri + ": " + locked.ToString();
      return false;
    }
  }
  // A live camera's first frame, so that what it reports applying comes from a frame it took
  // (libcamera reports it in each request's metadata); a replay keeps every frame.
  if ((*source)->Info().driver != "replay") {
    if (config->software_trigger) static_cast<void>((*source)->Trigger());
    Frame first;
    static_cast<void>((*source)->NextFrame(&first, std::chrono::milliseconds(1000)));
  }
  const SourceInfo info = (*source)->Info();
  std::cerr << "raycal capture: " << (camera.empty() ? "" : "camera '" + camera + "': ") << uri
            << " runs at " << info.width << "x" << info.height << " " << info.pixel_format << ", "
            << NumberText(info.frames_per_second, "frames/s") << ", exposure "
            << NumberText(info.exposure_us, "us")
            << (info.exposure_mode.empty() ? "" : " (" + info.exposure_mode + ")") << ", gain "
            << NumberText(info.gain_db, "dB") << "\n";
  return true;
}

struct LoopLimits {
  uint64_t max_frames = 0;  // frames (one camera) or frame sets (a rig); 0: none
  double duration_s = 0.0;  // 0: none
};

// How the capture loop ended.
struct LoopEnd {
  std::string ended_by = "the source ended";
  bool failed = false;
  std::string error;
};

uint64_t Seen(const CaptureProgress& progress) { return progress.frames_seen; }
uint64_t Seen(const RigCaptureProgress& progress) { return progress.sets_seen; }

// The capture loop of one camera's session (CaptureSession, FrameDecision) or of a rig's
// (RigCaptureSession, RigDecision): until a signal, the limits, the end of the sources, an error
// or the operator's Q. `triggered` get a software trigger before every step. `show` (null when
// headless) draws the window and returns the operator's key; headless runs print the progress line
// and rewrite the coverage images every 2 s.
template <typename Session, typename Decision>
LoopEnd RunLoop(Session* session, const std::vector<FrameSource*>& triggered,
                const LoopLimits& limits, const std::function<ViewAction()>& show) {
  LoopEnd end;
  ProgressLine progress_line(std::chrono::milliseconds(1000));
  auto last_coverage_write = std::chrono::steady_clock::now();
  int coverage_written_at = -1;
  // The handlers end the capture loop; the calibration after it can be cut short by a second
  // Ctrl-C, which leaves the set as valid as ever.
  const auto started = std::chrono::steady_clock::now();
  for (StopSignals signals;;) {
    if (signals.received() != 0) {
      end.ended_by = signals.received() == SIGINT ? "interrupted (SIGINT)" : "stopped (SIGTERM)";
      break;
    }
    if (limits.max_frames > 0 && Seen(session->Progress()) >= limits.max_frames) {
      end.ended_by = "ended after --max-frames " + std::to_string(limits.max_frames);
      break;
    }
    if (limits.duration_s > 0.0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count() >=
            limits.duration_s) {
      end.ended_by = "ended after --duration " + NumberText(limits.duration_s, "s");
      break;
    }
    for (FrameSource* source : triggered) {
      if (Status status = source->Trigger(); !status.ok()) {
        end.error =
            "the software trigger of " + source->Info().uri + " failed (" + status.ToString() + ")";
        end.failed = true;
        break;
      }
    }
    if (end.failed) break;
    Decision decision;
    const StepResult step = session->Step(&decision, &end.error);
    if (step == StepResult::kEndOfStream) break;
    if (step == StepResult::kError) {
      end.failed = true;
      break;
    }
    if (!show) {
      const auto progress = session->Progress();
      progress_line.Show(progress.OneLine(), false);
      const auto now = std::chrono::steady_clock::now();
      if (progress.accepted != coverage_written_at &&
          now - last_coverage_write > std::chrono::seconds(2)) {
        std::string error;
        if (!session->WriteCoverageImage(&error))
          std::cerr << "raycal capture: warning: " << error << "\n";
        coverage_written_at = progress.accepted;
        last_coverage_write = now;
      }
      continue;
    }
    const ViewAction action = show();
    if (action == ViewAction::kFinish) {
      end.ended_by = "finished by the operator";
      break;
    }
    std::string key_error;
    if (action == ViewAction::kAccept && !session->AcceptNow(&key_error))
      std::cerr << "raycal capture: " << key_error << "\n";
    if (action == ViewAction::kUndo && !session->UndoLast(&key_error))
      std::cerr << "raycal capture: " << key_error << "\n";
    if (action == ViewAction::kToggleAuto) session->SetAutoAccept(!session->auto_accept());
  }
  if (!show) {
    progress_line.Show(session->Progress().OneLine(), true);
    progress_line.End();
  }
  return end;
}

// Stops the sources, then waits for every accepted frame to be on disk. False (with *end's error)
// when the loop failed or a write did.
template <typename Session>
bool StopAndSave(Session* session, const std::vector<std::unique_ptr<FrameSource>>& sources,
                 LoopEnd* end) {
  for (const std::unique_ptr<FrameSource>& source : sources)
    if (Status stopped = source->Stop(); !stopped.ok())
      std::cerr << "raycal capture: warning: " << source->Info().uri << " did not stop cleanly ("
                << stopped.ToString() << "); the set holds every accepted frame\n";
  // Every accepted frame on disk before the set is called complete (the writer threads' queues).
  std::string save_error;
  if (!session->WaitSaved(&save_error)) {
    end->failed = true;
    end->error = end->error.empty() ? save_error : end->error + "; " + save_error;
  }
  return !end->failed;
}

}  // namespace

int RunCapture(int argc, char** argv) {
  auto app = MakeApp("capture",
                     "Guided capture session: shows the live frame with the detected board, the "
                     "coverage of the image by accepted boards, the region calibrated so far and "
                     "where to put the board next; accepts still, sharp, complete and new frames "
                     "into the captured set SET_DIR; on finish (Q, Ctrl-C, or the end of a replay) "
                     "calibrates and writes SET_DIR/model.json. With several --source, a rig: "
                     "frames of all sources paired into sets, a set accepted when the board is "
                     "still in every camera that sees it, written as a rig set (one folder per "
                     "camera) and calibrated as a rig into SET_DIR/model.json. Details: "
                     "docs/capture.md.");
  std::vector<std::string> uris, names;
  std::string board_spec, set_dir;
  bool headless = false, video = false, manual = false;
  RigCaptureOptions rig_options;
  CaptureOptions& options = rig_options.camera;
  app->add_option("--source", uris,
                  "frame source URI: replay:PATH[?fps=N&loop=1], v4l2:/dev/videoN, "
                  "libcamera:ID, aravis:ADDRESS; repeat it for a rig (synchronised capture)")
      ->required()
      ->take_all();
  app->add_option("--name", names,
                  "with several --source: each camera's folder in the rig set, once per --source "
                  "in the same order (default cam0, cam1, ...; the rig frame is the camera whose "
                  "name comes first in file-name order)");
  double sync_ms = 10.0;
  app->add_option("--sync-ms", sync_ms,
                  "with several live cameras: the largest difference of the timestamps of the "
                  "frames of one set, milliseconds (replays pair by file name or frame index)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app->add_option("--shared-boards", rig_options.wanted_shared_boards,
                  "with several --source: boards each pair of cameras should share; a set that "
                  "adds one to a pair with fewer is accepted even when it is new to no camera")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app->add_option("--board", board_spec,
                  "board SPEC, e.g. checkerboard:9x6:0.025 (default: the one a "
                  "replayed captured set records)");
  app->add_option("-o,--output", set_dir,
                  "the captured set (a rig set with several --source) to create (a new or empty "
                  "folder)")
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
  // Camera settings: every value VALUE (every camera) or NAME=VALUE (one camera of a rig).
  CLI::App* settings = app->add_option_group(
      "Camera settings",
      "Each applies to every --source; with several, NAME=VALUE (NAME from --name, else cam0, "
      "cam1, ...) applies to that camera only and wins over a VALUE for all, e.g. --exposure-us "
      "8000 --exposure-us wide=20000. Each camera's session.json records what it applied.");
  std::map<std::string, std::vector<std::string>> given;  // option -> its values
  const auto add_setting = [&](const std::string& name, const std::string& help,
                               const CLI::Validator& check) {
    settings->add_option(name, given[name], help)->check(PerCamera(check));
  };
  const CLI::Validator any;
  add_setting("--size",
              "image size WxH in pixels (a centred region on GigE cameras; default: the "
              "camera's; `raycal devices` lists the sizes)",
              any);
  add_setting("--pixel-format",
              "the camera's pixel format as its backend names it (Mono8, YUYV, R8, ...; "
              "`raycal devices` lists them)",
              any);
  add_setting("--fps", "frame rate, frames/s", NumberAbove(0.0, false, "POSITIVE"));
  add_setting("--exposure-us", "fixed exposure time, microseconds (automatic exposure off)",
              NumberAbove(0.0, false, "POSITIVE"));
  add_setting("--gain-db", "fixed gain, dB (automatic gain off)",
              NumberAbove(0.0, true, "NONNEGATIVE"));
  add_setting("--auto-exposure",
              "on: automatic exposure and gain during the capture; lock: automatic for --settle "
              "seconds, then fixed where they got to, so the set keeps one exposure; off: fixed "
              "at the camera's current values (default: as the camera is)",
              CLI::IsMember({"on", "off", "lock"}));
  add_setting("--settle",
              "seconds automatic exposure runs before --auto-exposure lock fixes it (default 2)",
              NumberAbove(0.0, true, "NONNEGATIVE"));
  add_setting("--trigger",
              "software: one frame per request, as fast as the session takes them; or a "
              "hardware input line (e.g. Line0) whose pulses start frames",
              any);
  LoopLimits limits;
  app->add_option("--max-frames", limits.max_frames,
                  "end the session after this many frames, or frame sets with several --source "
                  "(for scripted sessions)")
      ->check(CLI::PositiveNumber);
  app->add_option("--duration", limits.duration_s, "end the session after this many seconds")
      ->check(CLI::PositiveNumber);
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;

  const bool rig = uris.size() > 1;
  if (!names.empty() && names.size() != uris.size())
    return Fail("capture", "--name is given " + std::to_string(names.size()) + " times for " +
                               std::to_string(uris.size()) +
                               " sources; give it once per --source, in the same order");
  if (!rig && !names.empty())
    return Fail("capture", "--name names the cameras of a rig: give it with several --source");
  for (size_t c = names.size(); rig && c < uris.size(); ++c)
    names.push_back("cam" + std::to_string(c));
  rig_options.sync_tolerance = std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::duration<double, std::milli>(sync_ms));

  // Replays of captured sets: independent stills, and the board they record.
  std::string error;
  bool all_replay_sets = true;
  std::string replayed_board;
  for (const std::string& uri : uris) {
    bool is_set = false;
    std::string recorded;
    if (!ReplayedSet(uri, &is_set, &recorded, &error)) return Fail("capture", error);
    all_replay_sets = all_replay_sets && is_set;
    if (recorded.empty()) continue;
    if (board_spec.empty() && !replayed_board.empty() && recorded != replayed_board)
      return Fail("capture", "the replayed sets record different boards (" + replayed_board +
                                 " and " + recorded + "); give --board");
    if (replayed_board.empty()) replayed_board = recorded;
  }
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
  std::vector<CameraRequest> requests;
  if (!RequestsFor(given, names, uris.size(), &requests, &error)) return Fail("capture", error);
  std::vector<std::unique_ptr<FrameSource>> sources(uris.size());
  std::vector<FrameSource*> triggered;
  for (size_t c = 0; c < uris.size(); ++c) {
    StreamConfig config;
    if (!StartSource(uris[c], rig ? names[c] : "", requests[c], &sources[c], &config, &error))
      return Fail("capture", rig ? "camera '" + names[c] + "': " + error : error);
    if (config.software_trigger) triggered.push_back(sources[c].get());
  }
  if (rig) {
    std::vector<SourceInfo> infos;
    for (const auto& source : sources) infos.push_back(source->Info());
    PairingRule pairing = PairingRule::kByTime;
    if (!PairingRuleOf(infos, &pairing, &error)) return Fail("capture", error);
  }
  std::unique_ptr<CaptureView> view;
  if (!headless) {
    view = CaptureView::Open("raycal capture", &error);
    if (!view) return Fail("capture", error);
  }

  // A captured set's frames were accepted one by one as still shots; a recording (any other folder)
  // and a camera are videos, stillness judged by motion between frames.
  options.independent_frames = all_replay_sets;
  options.auto_accept = headless || !manual;
  if (!rig) {
    std::unique_ptr<CaptureSession> session =
        CaptureSession::Create(sources[0].get(), board, set_dir, options, nullptr, &error);
    if (!session) return Fail("capture", error);
    std::function<ViewAction()> show;
    if (view) show = [&] { return view->ShowAndPoll(*session, 1); };
    LoopEnd end = RunLoop<CaptureSession, FrameDecision>(session.get(), triggered, limits, show);
    view.reset();
    const bool saved = StopAndSave(session.get(), sources, &end);
    if (!saved) {
      std::cerr << "raycal capture: error: " << end.error
                << ". Calibrate it with: raycal calibrate " << set_dir << " -o " << set_dir
                << "/model.json\n";
      return 1;
    }
    std::cerr << "raycal capture: " << end.ended_by << "; the captured set " << set_dir
              << " is complete with " << session->Progress().accepted
              << " frames. Calibrating...\n";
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

  std::vector<RigCamera> cameras;
  for (size_t c = 0; c < uris.size(); ++c) cameras.push_back({names[c], sources[c].get()});
  std::unique_ptr<RigCaptureSession> session =
      RigCaptureSession::Create(cameras, board, set_dir, rig_options, &error);
  if (!session) return Fail("capture", error);
  std::cerr << "raycal capture: a rig of " << uris.size() << " cameras, frames paired by "
            << PairingRuleName(session->pairing()) << "\n";
  std::vector<CoverageLayer> layers;
  std::function<ViewAction()> show;
  if (view) show = [&] { return view->ShowAndPoll(DrawRigCaptureOverlay(*session, &layers), 1); };
  LoopEnd end = RunLoop<RigCaptureSession, RigDecision>(session.get(), triggered, limits, show);
  view.reset();
  const bool saved = StopAndSave(session.get(), sources, &end);
  if (!saved) {
    std::cerr << "raycal capture: error: " << end.error << ". Calibrate it with: raycal calibrate "
              << set_dir << " -o " << set_dir << "/model.json\n";
    return 1;
  }
  const RigCaptureProgress progress = session->Progress();
  std::cerr << "raycal capture: " << end.ended_by << "; the rig set " << set_dir
            << " is complete with " << progress.accepted << " sets. Calibrating the rig...\n";
  RigCaptureResult result;
  if (!session->Finish(&result, &error))
    return Fail("capture", error + " (the rig set " + set_dir + " is valid)");
  std::cout << "rig set: " << result.rig_dir << " (" << result.sets << " sets)\n";
  for (size_t c = 0; c < result.cameras.size(); ++c)
    std::cout << "camera " << names[c] << ": " << result.cameras[c].set_dir << " ("
              << result.cameras[c].frames << " frames), coverage "
              << result.cameras[c].coverage_path << "\n";
  std::cout << "summary: " << result.summary_path << "\n";
  for (const CameraPair& pair : progress.pairs)
    std::cout << "pair " << names[pair.a] << "-" << names[pair.b] << ": " << pair.shared
              << " shared boards\n";
  std::cout << (progress.unconnected.empty()
                    ? std::string("every camera connected through shared boards")
                    : "not connected through shared boards: " +
                          [&] {
                            std::string list;
                            for (const std::string& name : progress.unconnected)
                              list += (list.empty() ? "" : ", ") + name;
                            return list;
                          }())
            << "\n";
  if (!result.calibrated)
    return Fail("capture", "the rig calibration failed: " + result.calibration_note +
                               " (the rig set " + set_dir +
                               " is valid; add sets and run raycal calibrate)");
  std::cout << "model: " << result.model_path << "\n" << result.statistics;
  return 0;
}

}  // namespace raycal
