// Folders of image files as frame sources see them: which files are images, in which order, and
// how one decodes to a Frame's pixels. Shared by the replay backend and by readers of captured sets
// (acquire/captured_set.h), so that both agree on what a plain image folder holds.
#ifndef RAYCAL_DRIVERS_REPLAY_IMAGE_FOLDER_H_
#define RAYCAL_DRIVERS_REPLAY_IMAGE_FOLDER_H_

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "drivers/status.h"

namespace raycal {

// True for the names of files read as images: extension .png, .jpg, .jpeg or .pgm, in any case.
// Temporary files of atomic writes ("0003.png.tmp.123") are not images.
bool IsImageFileName(const std::string& name);

// The order frames are served in: file names compared with runs of digits taken as numbers, so
// "img2.png" comes before "img10.png" and "9999.png" before "10000.png"; names equal as numbers
// ("01" and "1") fall back to plain byte order, so the order is total.
bool FileNameLess(const std::string& a, const std::string& b);

// The image files directly inside `dir` (not recursive: subfolders such as gt/ are ignored, even
// when named like an image), as bare file names in FileNameLess order. Only regular files (or
// symbolic links to them) are frames: an image name on a FIFO, socket, device or dangling link is
// a kIoError naming it (reading a FIFO would hang). kNotFound when `dir` is not a folder; an empty
// list is not an error.
Status ListImageFiles(const std::string& dir, std::vector<std::string>* names);

// Decodes `path` pixel-exactly (cv::IMREAD_UNCHANGED) to a Frame's pixel types: CV_8UC1 and
// CV_16UC1 grey and CV_8UC3 BGR as stored; 8-bit BGRA (and grey with alpha) loses its alpha
// channel and becomes BGR. kNotFound for a missing file, kIoError naming the file for one that is
// unreadable or corrupt or not a regular file (a FIFO, device or folder: refused before any read,
// so nothing waits on it), kUnsupported for pixel types raycal does not handle (16-bit colour,
// floating point).
Status ReadFrameImage(const std::string& path, cv::Mat* image);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_REPLAY_IMAGE_FOLDER_H_
