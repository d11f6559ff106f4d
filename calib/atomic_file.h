// Atomic file writes: the content goes to a temporary file beside the target, is fsync'ed, then
// renamed over the target, and the folder is fsync'ed; a reader (or a crash) sees either the old
// file or the whole new one, never a part.
//
// The temporary file is `TARGET.tmp.PID` (PID: the writing process). A process killed between
// creating it and the rename leaves it behind; the next write of the same target removes every
// `TARGET.tmp.PID` whose process no longer exists (kill(PID, 0) fails with ESRCH). A temporary file
// of a live process is left alone, and nothing else in the folder is touched. No signal handler is
// installed: a library cannot know what else a signal must do, and the next write cleans up.
// (On a folder shared between machines a PID names a process of this machine only: do not let two
// machines write the same target.)
//
// Inputs are read whole, from regular files only and up to kMaxReadFileBytes, so that a device
// (/dev/zero), a FIFO or a huge file is refused at once instead of being read for ever.
#ifndef RAYCAL_CALIB_ATOMIC_FILE_H_
#define RAYCAL_CALIB_ATOMIC_FILE_H_

#include <cstddef>
#include <string>
#include <string_view>

namespace raycal {

// The largest file ReadFile reads: 256 MiB, far above any input raycal writes (a model file is a
// few MB, a corners.vnl of 10,000 images of 54 points about 20 MB).
inline constexpr size_t kMaxReadFileBytes = size_t{256} << 20;

// Writes `content` to `path` atomically, first removing temporary files that dead writers of
// `path` left. Returns false and a sentence naming the file and the system error (for example
// "No space left on device") in *error.
[[nodiscard]] bool WriteFileAtomically(const std::string& path, std::string_view content,
                                       std::string* error);

// Removes `path` and fsyncs its folder, so the removal survives a crash. A missing file is not an
// error.
[[nodiscard]] bool RemoveFileDurably(const std::string& path, std::string* error);

// Removes the `path`.tmp.PID files whose process PID is not alive (see above). Returns false and
// a sentence when one cannot be removed.
[[nodiscard]] bool RemoveStaleTemporaryFiles(const std::string& path, std::string* error);

// Reads a whole regular file of at most `max_bytes`. Returns false and a sentence naming the file
// in *error: missing, unreadable, not a regular file (a folder, a device, a FIFO) or too large.
[[nodiscard]] bool ReadFile(const std::string& path, std::string* content, std::string* error,
                            size_t max_bytes = kMaxReadFileBytes);

}  // namespace raycal

#endif  // RAYCAL_CALIB_ATOMIC_FILE_H_
