// Video files as a replay source: `replay:FILE.mp4` (or .avi, .mkv, .mov) through OpenCV's videoio
// (FFmpeg). replay_source.cc dispatches here for a video file name; IsVideoFileName is for anyone
// who lists recordings.
//
// Frames are BGR8 as decoded; timestamps are the recording's (the decoder's position of the frame,
// CAP_PROP_POS_MSEC, in nanoseconds), so frames of several recordings can be paired by time or by
// index; sequence numbers are the frame index from 0 (and go on across loops). fps paces the
// replay as for folders. A frame the decoder cannot give ends the stream (kEndOfStream, or with
// loop=1 the replay starts again at the first frame).
#ifndef RAYCAL_DRIVERS_REPLAY_VIDEO_FILE_H_
#define RAYCAL_DRIVERS_REPLAY_VIDEO_FILE_H_

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "drivers/frame_source.h"

namespace raycal {

// True for names ending in .mp4, .avi, .mkv or .mov, any case.
bool IsVideoFileName(const std::string& path);

// kNotFound when the file does not exist or is not a regular file; kIoError when OpenCV cannot
// open it or decode its first frame.
Status OpenVideoReplaySource(const SourceUri& uri, double fps, bool loop,
                             std::unique_ptr<FrameSource>* source);

// Configure() of every replay (replay_source.cc): only what the recording is; sets *fps from
// config.frames_per_second when that is positive.
Status ConfigureReplay(const SourceInfo& info, const StreamConfig& config, double* fps);
// The pacing of every replay at fps frames/s (0: as fast as asked): waits until frame `sequence`
// (counted from 0 at start) is due; kTimeout after waiting `timeout` when it is due later.
Status WaitForReplayFrame(std::chrono::steady_clock::time_point start, uint64_t sequence,
                          double fps, std::chrono::milliseconds timeout);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_REPLAY_VIDEO_FILE_H_
