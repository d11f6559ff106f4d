// Atomic file writes: the content goes to a temporary file beside the target, is fsync'ed, then
// renamed over the target, and the folder is fsync'ed; a reader (or a crash) sees either the old
// file or the whole new one, never a part.
#ifndef RAYCAL_CALIB_ATOMIC_FILE_H_
#define RAYCAL_CALIB_ATOMIC_FILE_H_

#include <string>
#include <string_view>

namespace raycal {

// Writes `content` to `path` atomically. Returns false and a sentence naming the file and the
// system error (for example "No space left on device") in *error.
bool WriteFileAtomically(const std::string& path, std::string_view content, std::string* error);

// Removes `path` and fsyncs its folder, so the removal survives a crash. A missing file is not an
// error.
bool RemoveFileDurably(const std::string& path, std::string* error);

// Reads a whole file. Returns false and a sentence naming the file in *error.
bool ReadFile(const std::string& path, std::string* content, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_ATOMIC_FILE_H_
