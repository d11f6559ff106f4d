#include "drivers/aravis/gige_server.h"

#include <arpa/inet.h>
#include <arv.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "drivers/aravis/genicam_format.h"
#include "drivers/pixel_conversion.h"

namespace raycal {

struct GigeServer::Impl {
  std::vector<cv::Mat> frames;
  ArvGvFakeCamera* gv_camera = nullptr;
  ArvFakeCamera* camera = nullptr;  // owned by gv_camera
  std::atomic<uint64_t> frames_sent{0};
  bool loop = true;

  ~Impl() {
    // Joins the simulator's thread, the only caller of Fill, before the frames go.
    if (gv_camera != nullptr) g_object_unref(gv_camera);
  }

  uint32_t Register(uint32_t address) const {
    guint32 value = 0;
    arv_fake_camera_read_register(camera, address, &value);
    return value;
  }

  // The simulator's fill-pattern callback, on its streaming thread: copies the next frame.
  static void Fill(ArvBuffer* buffer, void* user_data, guint32 /*exposure_us*/, guint32 /*gain*/,
                   ArvPixelFormat pixel_format) {
    auto* impl = static_cast<Impl*>(user_data);
    // The simulator hands us its outgoing buffer, allocated for the payload at stream start.
    // Aravis exposes it as const, and reports its received size (zero here), not its capacity.
    void* data = const_cast<void*>(arv_buffer_get_data(buffer, nullptr));
    const size_t size = arv_fake_camera_get_payload(impl->camera);
    const uint64_t index = impl->frames_sent.fetch_add(1);
    if (!impl->loop && index + 1 >= impl->frames.size()) {
      // The last frame (or, after a restart, a black one) is sent; then the acquisition stops,
      // which the simulator's thread reads before its next frame.
      arv_fake_camera_write_register(impl->camera, ARV_FAKE_CAMERA_REGISTER_ACQUISITION, 0);
      if (index >= impl->frames.size()) {
        std::memset(data, 0, size);
        return;
      }
    }
    const cv::Mat& frame = impl->frames[index % impl->frames.size()];
    const cv::Rect roi(static_cast<int>(impl->Register(ARV_FAKE_CAMERA_REGISTER_X_OFFSET)),
                       static_cast<int>(impl->Register(ARV_FAKE_CAMERA_REGISTER_Y_OFFSET)),
                       static_cast<int>(impl->Register(ARV_FAKE_CAMERA_REGISTER_WIDTH)),
                       static_cast<int>(impl->Register(ARV_FAKE_CAMERA_REGISTER_HEIGHT)));
    WireFormat format;
    if (!WireFormatFromCode(pixel_format, &format) ||
        !ImageToLayout(frame, roi, WireFormatLayout(format), data, size).ok()) {
      // A format or region this recording cannot give: a black frame rather than stale bytes.
      std::memset(data, 0, size);
    }
  }
};

namespace {

constexpr uint16_t kGvcpPort = 3956;

// The IPv4 address of `address`, an interface name ("lo") or an interface's address
// ("127.0.0.1"); false when no interface has it.
bool InterfaceAddress(const std::string& address, in_addr* ip) {
  ifaddrs* interfaces = nullptr;
  if (getifaddrs(&interfaces) != 0) return false;
  bool found = false;
  for (const ifaddrs* it = interfaces; it != nullptr && !found; it = it->ifa_next) {
    if (it->ifa_addr == nullptr || it->ifa_addr->sa_family != AF_INET) continue;
    const in_addr candidate = reinterpret_cast<const sockaddr_in*>(it->ifa_addr)->sin_addr;
    char text[INET_ADDRSTRLEN] = {};
    inet_ntop(AF_INET, &candidate, text, sizeof text);
    if (address == it->ifa_name || address == text) {
      *ip = candidate;
      found = true;
    }
  }
  freeifaddrs(interfaces);
  return found;
}

// Aravis's simulator shares its GVCP port with whatever already listens there and then "runs"
// without receiving a packet; binding the port exclusively first finds such a listener.
Status CheckGvcpPortFree(const std::string& address) {
  in_addr ip{};
  if (!InterfaceAddress(address, &ip)) return Status::Ok();  // the simulator says what is wrong
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Status::Ok();
  sockaddr_in local{};
  local.sin_family = AF_INET;
  local.sin_port = htons(kGvcpPort);
  local.sin_addr = ip;
  const bool bound = bind(fd, reinterpret_cast<const sockaddr*>(&local), sizeof local) == 0;
  const int error = errno;
  close(fd);
  if (!bound && error == EADDRINUSE) {
    return Status(StatusCode::kBusy,
                  "UDP port " + std::to_string(kGvcpPort) + " on '" + address +
                      "' is in use: another GigE Vision camera (or serve-gige) listens there; "
                      "stop it, or serve on another address");
  }
  return Status::Ok();
}

}  // namespace

GigeServer::GigeServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
GigeServer::~GigeServer() = default;

uint64_t GigeServer::frames_sent() const { return impl_->frames_sent.load(); }

Status CheckGigeServerOptions(const GigeServerOptions& options) {
  WireFormat format;
  if (!options.pixel_format.empty() && !ParseWireFormat(options.pixel_format, &format)) {
    return Status(StatusCode::kInvalidArgument,
                  "unknown pixel format '" + options.pixel_format +
                      "': use Mono8, Mono16, RGB8, BayerRG8, BayerGR8, BayerGB8 or BayerBG8");
  }
  if (!(options.frames_per_second >= 0.1 && options.frames_per_second <= 1000.0)) {
    return Status(StatusCode::kInvalidArgument, "the frame rate must lie in 0.1..1000 frames/s");
  }
  if (!(options.lost_packet_ratio >= 0.0 && options.lost_packet_ratio <= 1.0)) {
    return Status(StatusCode::kInvalidArgument, "the lost packet ratio must lie in 0..1");
  }
  if (!(options.trigger_poll_hz > 0.0)) {
    return Status(StatusCode::kInvalidArgument, "the trigger poll rate must be positive");
  }
  // The bootstrap register holds the serial number in 16 bytes, its terminating NUL included.
  if (options.serial_number.empty() || options.serial_number.size() > kMaxSerialNumberLength) {
    return Status(
        StatusCode::kInvalidArgument,
        "serial number '" + options.serial_number + "' has " +
            std::to_string(options.serial_number.size()) + " characters; GigE Vision allows 1 to " +
            std::to_string(kMaxSerialNumberLength) + " (a 16-byte field with its terminating NUL)");
  }
  return CheckGvcpPortFree(options.address);
}

Status GigeServer::Start(std::vector<cv::Mat> frames, const GigeServerOptions& options,
                         std::unique_ptr<GigeServer>* server) {
  if (frames.empty()) return Status(StatusCode::kInvalidArgument, "there are no frames to serve");
  const cv::Mat& first = frames.front();
  if (first.type() != CV_8UC1 && first.type() != CV_16UC1 && first.type() != CV_8UC3) {
    return Status(StatusCode::kInvalidArgument,
                  "frames must be 8-bit grey, 16-bit grey or 8-bit BGR to be served");
  }
  for (size_t i = 1; i < frames.size(); ++i) {
    if (frames[i].size() != first.size() || frames[i].type() != first.type()) {
      return Status(StatusCode::kInvalidArgument, "frame " + std::to_string(i) +
                                                      " differs in size or type from frame 0; a "
                                                      "camera serves one format");
    }
  }
  if (Status status = CheckGigeServerOptions(options); !status.ok()) return status;
  WireFormat format = first.type() == CV_8UC1    ? WireFormat::kMono8
                      : first.type() == CV_16UC1 ? WireFormat::kMono16
                                                 : WireFormat::kRgb8;
  if (!options.pixel_format.empty()) ParseWireFormat(options.pixel_format, &format);
  if (first.type() == CV_16UC1 && format != WireFormat::kMono16) {
    return Status(StatusCode::kInvalidArgument, "16-bit frames can only be served as Mono16");
  }

  auto impl = std::make_unique<Impl>();
  impl->frames = std::move(frames);
  impl->loop = options.loop;
  impl->gv_camera = ARV_GV_FAKE_CAMERA(g_object_new(
      ARV_TYPE_GV_FAKE_CAMERA, "interface-name", options.address.c_str(), "serial-number",
      options.serial_number.c_str(), "gvsp-lost-ratio", options.lost_packet_ratio, nullptr));
  if (!arv_gv_fake_camera_is_running(impl->gv_camera)) {
    return Status(StatusCode::kIoError,
                  "cannot serve a GigE Vision camera on '" + options.address +
                      "': no such interface, or UDP port 3956 is in use by another camera");
  }
  ArvFakeCamera* camera = arv_gv_fake_camera_get_fake_camera(impl->gv_camera);
  impl->camera = camera;
  const cv::Mat& frame = impl->frames.front();
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, frame.cols);
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, frame.rows);
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_X_OFFSET, 0);
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_Y_OFFSET, 0);
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_WIDTH, frame.cols);
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_HEIGHT, frame.rows);
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT,
                                 WireFormatCode(format));
  arv_fake_camera_write_register(
      camera, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US,
      static_cast<guint32>(std::lround(1e6 / options.frames_per_second)));
  arv_fake_camera_set_trigger_frequency(camera, options.trigger_poll_hz);
  arv_fake_camera_set_fill_pattern(camera, &Impl::Fill, impl.get());
  server->reset(new GigeServer(std::move(impl)));
  return Status::Ok();
}

}  // namespace raycal
