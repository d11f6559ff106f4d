// GigeServer: serves a sequence of frames as a real GigE Vision camera (GVCP control on UDP port
// 3956 and a GVSP stream), using Aravis's own camera simulator (ArvGvFakeCamera). Any GigE Vision
// client, raycal's aravis: backend included, can open it by address, set its region, pixel
// format, exposure, gain, frame rate and trigger, and stream. It backs `raycal serve-gige`.
//
// Frames are served in order, looped or once (GigeServerOptions::loop): each outgoing GigE Vision
// frame is the next frame of the sequence, converted to the pixel format the client selected
// (drivers/pixel_conversion.h) and cut to the region it selected. The sensor size registers are set
// to the frames' size, so any size is served (the simulator's own limit is 2048x2048), and the full
// frame is the default region. Exposure and gain are accepted but do not change the pixels: the
// frames are recordings.
//
// Safety: the server answers discovery broadcasts on the interface it listens on. Tests run it in
// a private network namespace (drivers/aravis/private_network.h) on 127.0.0.1.
#ifndef RAYCAL_DRIVERS_ARAVIS_GIGE_SERVER_H_
#define RAYCAL_DRIVERS_ARAVIS_GIGE_SERVER_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "drivers/status.h"

namespace raycal {

// The longest serial number a GigE Vision camera reports: its bootstrap field is 16 bytes, the
// terminating NUL included.
constexpr size_t kMaxSerialNumberLength = 15;

struct GigeServerOptions {
  // Interface name ("lo") or IPv4 address of an interface ("127.0.0.1") to listen on.
  std::string address = "127.0.0.1";
  std::string serial_number = "RAYCAL01";  // 1 to kMaxSerialNumberLength characters
  // Pixel format selected at start (a name of genicam_format.h); empty: Mono8 for 8-bit grey
  // frames, Mono16 for 16-bit, RGB8 for colour. The client may select another one.
  std::string pixel_format;
  double frames_per_second = 25.0;  // initial AcquisitionFrameRate; the simulator allows 0.1..1000
  // Fraction of GVSP packets dropped on purpose (0..1), to test a client's loss handling.
  double lost_packet_ratio = 0.0;
  // How often the simulator looks for a software trigger: the upper bound of trigger latency is
  // its inverse. Its default (25 Hz) would make triggered capture slow.
  double trigger_poll_hz = 1000.0;
  // true: after the last frame the first follows again. false: each frame is sent once, then the
  // camera stops acquiring (it stays on the network and answers control; a client that starts
  // acquisition again gets one black frame and nothing more), as a camera whose scene ended.
  bool loop = true;
};

// Checks `options` without the frames, so that a program can refuse them before loading any:
// the names and ranges above, and that UDP port 3956 of the address is free (kBusy otherwise).
// GigeServer::Start checks them again.
Status CheckGigeServerOptions(const GigeServerOptions& options);

class GigeServer {
 public:
  // Starts serving `frames` (at least one; all of one size and type: CV_8UC1, CV_16UC1 or
  // CV_8UC3 BGR). kInvalidArgument for bad frames or options (a serial number longer than
  // kMaxSerialNumberLength); kBusy when UDP port 3956 of the address is in use already (another
  // server: checked by binding it exclusively just before the simulator starts); kIoError when
  // the address cannot be listened on (no such interface).
  static Status Start(std::vector<cv::Mat> frames, const GigeServerOptions& options,
                      std::unique_ptr<GigeServer>* server);

  // Stops serving; a connected client sees the camera vanish.
  ~GigeServer();

  // Frames sent so far (including ones whose packets were dropped on purpose).
  uint64_t frames_sent() const;

  struct Impl;

 private:
  explicit GigeServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_ARAVIS_GIGE_SERVER_H_
