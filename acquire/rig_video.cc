#include "acquire/rig_video.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "calib/atomic_file.h"
#include "drivers/frame_source.h"
#include "drivers/replay/video_file.h"

namespace raycal {
namespace {

namespace fs = std::filesystem;

constexpr char kHeader[] = "sync_index,cam_id,frame_index,frame_time";

// The video of camera `cam_id` in `dir` (cam_N with a video extension), or "".
std::string CameraVideo(const std::string& dir, int cam_id) {
  for (const char* extension : {".mp4", ".avi", ".mkv", ".mov"}) {
    const fs::path path = fs::path(dir) / ("cam_" + std::to_string(cam_id) + extension);
    std::error_code ec;
    if (fs::is_regular_file(path, ec)) return path.string();
  }
  return "";
}

}  // namespace

// The camera folders of WriteRigSetFromVideos, into out_dir.
static bool WriteCameras(const std::string& video_dir, const std::string& out_dir,
                         const std::map<int, std::map<int, int>>& sync_of,
                         const std::function<void(const std::string&)>& log, std::string* error);

bool ReadSyncCsv(const std::string& path, std::vector<SyncRow>* rows, std::string* error) {
  std::string text;
  if (!ReadFile(path, &text, error)) return false;
  std::istringstream in(text);
  std::string line;
  int number = 0;
  rows->clear();
  std::set<std::pair<int, int>> instants, frames;  // (cam, sync) and (cam, frame)
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string where = "timestamp table '" + path + "' line " + std::to_string(number);
    if (number == 1) {
      if (line != kHeader) {
        *error = where + " is '" + line + "', expected the header '" + kHeader + "'";
        return false;
      }
      continue;
    }
    if (line.empty()) continue;
    SyncRow row;
    char c1 = 0, c2 = 0, c3 = 0, extra = 0;
    if (std::sscanf(line.c_str(), "%d%c%d%c%d%c%lf %c", &row.sync_index, &c1, &row.cam_id, &c2,
                    &row.frame_index, &c3, &row.frame_time_s, &extra) != 7 ||
        c1 != ',' || c2 != ',' || c3 != ',' || row.sync_index < 0 || row.cam_id < 0 ||
        row.frame_index < 0) {
      *error = where + " is '" + line +
               "', expected sync_index,cam_id,frame_index,frame_time (three integers from 0 and "
               "a time in seconds)";
      return false;
    }
    if (!instants.insert({row.cam_id, row.sync_index}).second ||
        !frames.insert({row.cam_id, row.frame_index}).second) {
      *error = where + " gives camera " + std::to_string(row.cam_id) +
               " a second frame at one instant or a frame at two instants";
      return false;
    }
    rows->push_back(row);
  }
  if (rows->empty()) {
    *error = "timestamp table '" + path + "' has no rows";
    return false;
  }
  return true;
}

bool IsVideoRigFolder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_regular_file(fs::path(dir) / "timestamps.csv", ec)) return false;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind("cam_", 0) == 0 && IsVideoFileName(name)) return true;
  }
  return false;
}

bool WriteRigSetFromVideos(const std::string& video_dir, const std::string& out_dir,
                           const std::function<void(const std::string&)>& log, std::string* error) {
  std::vector<SyncRow> rows;
  if (!ReadSyncCsv((fs::path(video_dir) / "timestamps.csv").string(), &rows, error)) return false;
  std::map<int, std::map<int, int>> sync_of;  // cam -> frame index -> sync index
  for (const SyncRow& row : rows) sync_of[row.cam_id][row.frame_index] = row.sync_index;
  for (const auto& [cam, frames] : sync_of) {
    if (CameraVideo(video_dir, cam).empty()) {
      *error = "video rig '" + video_dir + "': the timestamp table lists camera " +
               std::to_string(cam) + " but there is no cam_" + std::to_string(cam) + ".mp4";
      return false;
    }
  }
  std::error_code ec;
  if (fs::exists(out_dir, ec) && !(fs::is_directory(out_dir, ec) && fs::is_empty(out_dir, ec))) {
    *error = "cannot write the rig set of '" + video_dir + "' into '" + out_dir +
             "': it must be a new or empty folder";
    return false;
  }
  // Written beside out_dir and renamed into place when whole: a failure leaves no partial set.
  const std::string final_dir = out_dir;
  const std::string staging = out_dir + ".partial." + std::to_string(::getpid());
  fs::remove_all(staging, ec);
  const bool ok = WriteCameras(video_dir, staging, sync_of, log, error);
  if (ok) {
    fs::remove(final_dir, ec);  // empty, if it exists
    fs::rename(staging, final_dir, ec);
    if (ec) {
      *error = "cannot move the rig set into '" + final_dir + "': " + ec.message();
    }
  }
  if (!ok || ec) {
    std::error_code ignored;
    fs::remove_all(staging, ignored);
    return false;
  }
  return true;
}

static bool WriteCameras(const std::string& video_dir, const std::string& out_dir,
                         const std::map<int, std::map<int, int>>& sync_of,
                         const std::function<void(const std::string&)>& log, std::string* error) {
  std::error_code ec;
  for (const auto& [cam, frames] : sync_of) {
    const std::string video = CameraVideo(video_dir, cam);
    const std::string camera_dir = (fs::path(out_dir) / ("cam_" + std::to_string(cam))).string();
    fs::create_directories(camera_dir, ec);
    if (ec) {
      *error = "cannot create '" + camera_dir + "': " + ec.message();
      return false;
    }
    std::unique_ptr<FrameSource> source;
    Status status = OpenFrameSource("replay:" + video, &source);
    if (status.ok()) status = source->Configure({});
    if (status.ok()) status = source->Start();
    if (!status.ok()) {
      *error = status.message();
      return false;
    }
    size_t written = 0;
    // The recording starts at the camera's first listed frame (video frame k is frame_index
    // first + k): caliscope's recordings are cut to the synchronised frames.
    const int first = frames.begin()->first;
    const int last = frames.rbegin()->first;
    for (int index = first; index <= last; ++index) {
      Frame frame;
      status = source->NextFrame(&frame, std::chrono::milliseconds(10000));
      if (!status.ok()) {
        *error = "video '" + video + "': the timestamp table lists frames " +
                 std::to_string(first) + " to " + std::to_string(last) + " but its frame " +
                 std::to_string(index - first) + " (frame_index " + std::to_string(index) +
                 ") cannot be read: " + status.message();
        return false;
      }
      const auto it = frames.find(index);
      if (it == frames.end()) continue;
      char name[32];
      std::snprintf(name, sizeof(name), "/%04d.png", it->second);
      std::vector<uchar> png;
      if (!cv::imencode(".png", frame.image, png)) {
        *error = "cannot encode frame " + std::to_string(index) + " of '" + video + "' as PNG";
        return false;
      }
      if (!WriteFileAtomically(camera_dir + name, std::string(png.begin(), png.end()), error))
        return false;
      ++written;
    }
    (void)source->Stop();
    if (log) log(video + ": " + std::to_string(written) + " frames into " + camera_dir);
  }
  return true;
}

}  // namespace raycal
