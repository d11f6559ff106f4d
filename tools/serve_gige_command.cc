// raycal serve-gige SET_DIR --address ADDR: a recorded set as a real GigE Vision camera.
#include <csignal>
#include <iostream>

#include "drivers/frame_source.h"
#include "tools/command.h"
#if RAYCAL_WITH_ARAVIS
#include "drivers/aravis/gige_server.h"
#endif

namespace raycal {

#if RAYCAL_WITH_ARAVIS
namespace {

// Reads every frame of the set through the replay backend. Unreadable frames are skipped with a
// warning (the replay names the file); frames of another size or type than the first are an error.
Status LoadSet(const std::string& set_dir, std::vector<cv::Mat>* frames) {
  std::unique_ptr<FrameSource> replay;
  if (Status status = OpenFrameSource("replay:" + set_dir, &replay); !status.ok()) return status;
  if (Status status = replay->Configure({}); !status.ok()) return status;
  if (Status status = replay->Start(); !status.ok()) return status;
  while (true) {
    Frame frame;
    const Status status = replay->NextFrame(&frame, std::chrono::milliseconds(10000));
    if (status.code() == StatusCode::kEndOfStream) break;
    if (status.code() == StatusCode::kIoError) {
      std::cerr << "raycal serve-gige: warning: skipping a frame: " << status.message() << "\n";
      continue;
    }
    if (!status.ok()) return status;
    frames->push_back(frame.image);
  }
  if (Status stopped = replay->Stop(); !stopped.ok()) return stopped;
  if (frames->empty()) {
    return Status(StatusCode::kNotFound, "'" + set_dir + "' holds no readable frame to serve");
  }
  return Status::Ok();
}

}  // namespace

int RunServeGige(int argc, char** argv) {
  auto app = MakeApp(
      "serve-gige",
      "Serves a recorded set (a captured set or a folder of images) as a GigE Vision camera, so "
      "that rig software can be tested without the camera. Frames are held in memory and served "
      "in order (once, or looped with --loop), in the pixel format and region the client "
      "selects. Answers discovery on the interface it listens on. Ends on Ctrl-C or SIGTERM. "
      "Format: docs/gige.md.");
  std::string set_dir;
  GigeServerOptions options;
  app->add_option("SET_DIR", set_dir, "the recorded set")->required();
  app->add_option("--address", options.address,
                  "interface name or IPv4 address to listen on (default 127.0.0.1)");
  app->add_option("--serial", options.serial_number,
                  "serial number the camera reports, 1 to " +
                      std::to_string(kMaxSerialNumberLength) + " characters (default RAYCAL01)");
  app->add_option("--pixel-format", options.pixel_format,
                  "initial pixel format: Mono8, Mono16, RGB8, BayerRG8, BayerGR8, BayerGB8, "
                  "BayerBG8 (default: from the frames)");
  app->add_option("--fps", options.frames_per_second, "initial frame rate, 0.1..1000 (default 25)");
  app->add_option("--lost-ratio", options.lost_packet_ratio,
                  "fraction of stream packets to drop, to test loss handling (default 0)");
  bool loop = false;
  app->add_flag("--loop", loop,
                "serve the set again after its last frame, until stopped (default: each frame "
                "once, then the camera stops acquiring)");
  if (int code = ParseCommandLine(*app, argc, argv); code >= 0) return code;
  options.loop = loop;
  // Refused before the set is loaded; Start checks again, as the port may be taken meanwhile.
  if (Status status = CheckGigeServerOptions(options); !status.ok())
    return Fail("serve-gige", status.message());

  std::vector<cv::Mat> frames;
  if (Status status = LoadSet(set_dir, &frames); !status.ok())
    return Fail("serve-gige", status.message());
  const cv::Mat first = frames.front();

  // Block the signals before the server starts its threads, so that they inherit the mask and
  // only sigwait below sees SIGINT and SIGTERM.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  sigset_t previous;
  pthread_sigmask(SIG_BLOCK, &stop_signals, &previous);
  std::unique_ptr<GigeServer> server;
  if (Status status = GigeServer::Start(std::move(frames), options, &server); !status.ok()) {
    pthread_sigmask(SIG_SETMASK, &previous, nullptr);
    return Fail("serve-gige", status.message());
  }
  std::cerr << "raycal serve-gige: serving " << set_dir << " (" << first.cols << "x" << first.rows
            << ") as GigE Vision camera " << options.serial_number << " on " << options.address
            << (loop ? ", looped" : ", each frame once") << "; Ctrl-C to stop" << std::endl;
  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  const uint64_t sent = server->frames_sent();
  server.reset();
  pthread_sigmask(SIG_SETMASK, &previous, nullptr);
  std::cerr << "raycal serve-gige: stopped after " << sent << " frames" << std::endl;
  return 0;
}

#else

int RunServeGige(int argc, char** argv) {
  return Fail("serve-gige",
              "raycal was built without GigE Vision; configure with "
              "-DRAYCAL_WITH_ARAVIS=ON (needs libaravis-dev)");
}

#endif

}  // namespace raycal
