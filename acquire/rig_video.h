// Video rigs: synchronised recordings of several cameras, one video per camera and a timestamp
// table pairing their frames, turned into a rig set (acquire/rig_set.h, docs/rig-set.md, "Video
// rigs"). The layout is caliscope's:
//   DIR/cam_N.mp4        camera N's recording (N = 0, 1, ...; .avi, .mkv, .mov too)
//   DIR/timestamps.csv   header "sync_index,cam_id,frame_index,frame_time", one row per frame kept:
//                        frame `frame_index` of camera `cam_id` was taken at instant
//                        `sync_index` (frame_time, seconds, is informative). The recording
//                        starts at the camera's smallest listed frame_index: its frame k is
//                        frame_index first + k (caliscope cuts its recordings so).
#ifndef RAYCAL_ACQUIRE_RIG_VIDEO_H_
#define RAYCAL_ACQUIRE_RIG_VIDEO_H_

#include <functional>
#include <string>
#include <vector>

namespace raycal {

struct SyncRow {
  int sync_index = 0;
  int cam_id = 0;
  int frame_index = 0;
  double frame_time_s = 0.0;
};

// Reads a timestamp table. False with a sentence naming the file and the line for a wrong header,
// a row that is not four numbers (three non-negative integers and a time), or two rows giving one
// camera's instant or frame twice.
[[nodiscard]] bool ReadSyncCsv(const std::string& path, std::vector<SyncRow>* rows,
                               std::string* error);

// Whether `dir` holds timestamps.csv and at least one cam_N video.
bool IsVideoRigFolder(const std::string& dir);

// Writes the rig set of the video rig `video_dir` into `out_dir` (new or empty): a plain image
// folder cam_N/ per camera of the table, frame `frame_index` of cam_N's video as SSSS.png with
// SSSS its sync_index (at least four digits), written beside out_dir and renamed into place when
// whole (a failure leaves nothing). Frames not in the table are skipped. `log` (optional) gets a
// line per camera. False with a sentence naming the file: no video for a camera of the table, a
// video that cannot be decoded, a frame the table lists beyond the video's end.
[[nodiscard]] bool WriteRigSetFromVideos(const std::string& video_dir, const std::string& out_dir,
                                         const std::function<void(const std::string&)>& log,
                                         std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_RIG_VIDEO_H_
