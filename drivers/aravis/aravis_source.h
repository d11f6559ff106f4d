// The GigE Vision / USB3 Vision backend (Aravis 0.8): source URI aravis:ADDRESS_OR_DEVICE_ID.
//
// ADDRESS is a camera's IPv4 address ("aravis:192.168.1.20"); it is opened directly, without
// discovery. DEVICE_ID is Aravis's id ("aravis:Basler-21234567", as `raycal devices` lists it);
// finding it needs device discovery, which broadcasts on every network interface of the host, so
// use ids only on the operator's own camera network.
//
// URI parameters (all optional):
//   packet_size=BYTES     GVSP packet size; default: the largest the path allows (auto), else 1500
//   socket_buffer=BYTES   receive buffer of the stream socket; default: 4 frames, at least 4 MiB
//                         (the kernel caps it at net.core.rmem_max, see docs/gige.md)
//   buffers=N             frames in flight between the stream thread and NextFrame (default 8)
//   probe_ms=MS           while no frame arrives, how often the control channel is checked for a
//                         lost camera (default 500)
//
// StreamConfig: width/height select a region centred on the sensor; pixel_format one of Mono8,
// Mono16, RGB8, BayerRG8/GR8/GB8/BG8 (empty: the camera's current one if convertible, else the
// first of those it offers); frames_per_second sets AcquisitionFrameRate; exposure_us sets
// ExposureTime (< 0: ExposureAuto Continuous); gain_db sets Gain (SFNC defines it in dB; cameras
// with only GainRaw take the number as is; < 0: GainAuto Continuous); software_trigger sets
// TriggerSelector FrameStart, TriggerMode On, TriggerSource Software; trigger_line the same with
// TriggerSource that line. Controls() reads the camera's features and bounds; LockAutoExposure()
// sets ExposureTime and Gain by hand at their current values where their automatic mode runs.
// Info() reads back what the camera applied (region, ExposureTime, Gain, AcquisitionFrameRate and
// the automatic modes) after Configure and after the lock.
//
// Frames: Mono8 -> CV_8UC1, Mono16 -> CV_16UC1, RGB8 and Bayer -> CV_8UC3 BGR (bilinear demosaic).
// Frame::sequence is the GigE Vision block id (it wraps at 65535 on GigE Vision 1.x cameras);
// Frame::timestamp_ns is the host's CLOCK_MONOTONIC time at which the frame's first packet came.
//
// Failures: a frame with lost packets is kIncompleteFrame (the stream goes on; counted in
// SourceStats::failed). A camera that stops answering its control channel (unplugged, powered off,
// process killed, heartbeat expired) is kDeviceLost from NextFrame within probe_ms plus Aravis's
// GVCP timeout and retries (3.1 s measured on loopback with the defaults, under the camera's own
// 3 s heartbeat timeout plus one probe); frames delivered earlier stay valid; Stop() then Start()
// reopens the camera and re-applies the last StreamConfig. Neither waits for the dead camera:
// its Aravis objects are released on a helper thread, which the destructor joins.
#ifndef RAYCAL_DRIVERS_ARAVIS_ARAVIS_SOURCE_H_
#define RAYCAL_DRIVERS_ARAVIS_ARAVIS_SOURCE_H_

#include <memory>
#include <vector>

#include "drivers/frame_source.h"

namespace raycal {

// Connects to the camera named by `uri` (scheme "aravis"). kNotFound when nothing answers at the
// address or id; kInvalidArgument for malformed parameters; kBusy when another host controls it.
Status OpenAravisSource(const SourceUri& uri, std::unique_ptr<FrameSource>* source);

// Appends the GigE Vision and USB3 Vision cameras found by discovery. Discovery broadcasts on every
// network interface, so it runs only when the environment variable RAYCAL_GIGE_DISCOVERY is 1;
// otherwise this returns kUnsupported saying so (cameras can still be opened by address).
Status ListAravisDevices(std::vector<DeviceInfo>* devices);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_ARAVIS_ARAVIS_SOURCE_H_
