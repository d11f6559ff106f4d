#include "calib/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <vector>

namespace raycal {
namespace {

constexpr char kTemporaryMark[] = ".tmp.";

std::string SystemError(const std::string& what, const std::string& path) {
  return what + " '" + path + "': " + std::strerror(errno);
}

std::string FolderOf(const std::string& path) {
  std::string folder = std::filesystem::path(path).parent_path().string();
  return folder.empty() ? "." : folder;
}

bool SyncFolderOf(const std::string& path, std::string* error) {
  const std::string folder = FolderOf(path);
  const int fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) {
    *error = SystemError("cannot open folder", folder);
    return false;
  }
  const bool ok = ::fsync(fd) == 0;
  if (!ok) *error = SystemError("cannot sync folder", folder);
  ::close(fd);
  return ok;
}

// The PID of a file named `target_name`.tmp.PID, or 0 for any other name.
pid_t TemporaryFilePid(const std::string& name, const std::string& target_name) {
  const std::string prefix = target_name + kTemporaryMark;
  if (name.size() <= prefix.size() || !name.starts_with(prefix)) return 0;
  const char* first = name.data() + prefix.size();
  const char* last = name.data() + name.size();
  pid_t pid = 0;
  const auto [end, ec] = std::from_chars(first, last, pid);
  if (ec != std::errc() || end != last || pid <= 0) return 0;
  return pid;
}

std::string DescribeFileType(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

// A size bound for people: "64 MiB", or "9 bytes" when not whole MiB.
std::string SizeBound(size_t bytes) {
  if (bytes % (size_t{1} << 20) == 0) return std::to_string(bytes >> 20) + " MiB";
  return std::to_string(bytes) + " bytes";
}

}  // namespace

bool RemoveStaleTemporaryFiles(const std::string& path, std::string* error) {
  const std::filesystem::path target(path);
  const std::string target_name = target.filename().string();
  if (target_name.empty()) return true;
  std::vector<std::string> stale;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(FolderOf(path), ec);
       !ec && it != std::filesystem::directory_iterator(); it.increment(ec)) {
    const pid_t pid = TemporaryFilePid(it->path().filename().string(), target_name);
    if (pid == 0 || pid == ::getpid()) continue;
    if (::kill(pid, 0) == 0 || errno != ESRCH) continue;  // alive (or not ours to judge)
    if (!it->is_regular_file(ec)) continue;
    stale.push_back(it->path().string());
  }
  for (const std::string& file : stale) {
    if (::unlink(file.c_str()) != 0 && errno != ENOENT) {
      *error = SystemError("cannot remove the temporary file a dead writer left", file);
      return false;
    }
  }
  return true;
}

bool WriteFileAtomically(const std::string& path, std::string_view content, std::string* error) {
  if (!RemoveStaleTemporaryFiles(path, error)) return false;
  const std::string temp = path + kTemporaryMark + std::to_string(::getpid());
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    *error = SystemError("cannot create", temp);
    return false;
  }
  size_t written = 0;
  while (written < content.size()) {
    const ssize_t n = ::write(fd, content.data() + written, content.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      *error = SystemError("cannot write", temp);
      ::close(fd);
      ::unlink(temp.c_str());
      return false;
    }
    written += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) {
    *error = SystemError("cannot sync", temp);
    ::close(fd);
    ::unlink(temp.c_str());
    return false;
  }
  if (::close(fd) != 0) {
    *error = SystemError("cannot close", temp);
    ::unlink(temp.c_str());
    return false;
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    *error = SystemError("cannot rename " + temp + " to", path);
    ::unlink(temp.c_str());
    return false;
  }
  return SyncFolderOf(path, error);
}

bool RemoveFileDurably(const std::string& path, std::string* error) {
  if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
    *error = SystemError("cannot remove", path);
    return false;
  }
  return SyncFolderOf(path, error);
}

bool ReadFile(const std::string& path, std::string* content, std::string* error, size_t max_bytes) {
  // O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused below anyway.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    *error = SystemError("cannot open", path);
    return false;
  }
  struct stat info;
  if (::fstat(fd, &info) != 0) {
    *error = SystemError("cannot read", path);
    ::close(fd);
    return false;
  }
  if (!S_ISREG(info.st_mode)) {
    *error = "cannot read '" + path + "': it is " + DescribeFileType(info.st_mode) +
             ", not a regular file; give the path of a file";
    ::close(fd);
    return false;
  }
  const std::string too_large =
      " more than the " + SizeBound(max_bytes) + " raycal reads from one file";
  if (static_cast<uintmax_t>(info.st_size) > max_bytes) {
    *error =
        "cannot read '" + path + "': it is " + std::to_string(info.st_size) + " bytes," + too_large;
    ::close(fd);
    return false;
  }
  std::string text(static_cast<size_t>(info.st_size), '\0');
  size_t used = 0;
  for (;;) {
    if (used == text.size()) {
      if (text.size() > max_bytes) break;  // the file grew past the bound while read
      text.resize(std::min(max_bytes + 1, std::max<size_t>(4096, 2 * text.size())));
    }
    const ssize_t n = ::read(fd, text.data() + used, text.size() - used);
    if (n < 0) {
      if (errno == EINTR) continue;
      *error = SystemError("cannot read", path);
      ::close(fd);
      return false;
    }
    if (n == 0) break;
    used += static_cast<size_t>(n);
  }
  ::close(fd);
  if (used > max_bytes) {
    *error = "cannot read '" + path + "': it is" + too_large;
    return false;
  }
  text.resize(used);
  *content = std::move(text);
  return true;
}

}  // namespace raycal
