#include "util/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "util/status.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

constexpr const char* kTempPrefix = ".tmp-";

std::string TempPathFor(const fs::path& target) {
  static std::atomic<unsigned> counter{0};
  const std::string stem = kTempPrefix + std::to_string(getpid()) + "-" +
                           std::to_string(counter++) + "-" + target.stem().string();
  return (target.parent_path() / (stem + target.extension().string())).string();
}

// Flushes the file's data to disk so the rename never exposes an empty file after a crash.
void SyncFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) throw ProcessingError("cannot reopen " + path + ": " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw ProcessingError("cannot sync " + path + ": " + std::strerror(err));
}

// The writer's pid of a temporary file name ".tmp-<pid>-...", or -1 for any other name.
long TempWriterPid(const std::string& name) {
  const std::string prefix = kTempPrefix;
  if (name.rfind(prefix, 0) != 0) return -1;
  size_t end = prefix.size();
  while (end < name.size() && name[end] >= '0' && name[end] <= '9') ++end;
  if (end == prefix.size() || end >= name.size() || name[end] != '-') return -1;
  return std::stol(name.substr(prefix.size(), end - prefix.size()));
}

}  // namespace

int RemoveStaleTemporaries(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return 0;
  std::vector<fs::path> stale;
  for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const long pid = TempWriterPid(it->path().filename().string());
    // kill(pid, 0) fails with ESRCH when no such process exists.
    if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) {
      stale.push_back(it->path());
    }
  }
  int removed = 0;
  for (const fs::path& p : stale) removed += fs::remove(p, ec) ? 1 : 0;
  return removed;
}

void WriteAtomically(const std::string& path,
                     const std::function<void(const std::string&)>& write) {
  const fs::path target(path);
  const std::string tmp = TempPathFor(target);
  try {
    write(tmp);
    if (!fs::exists(tmp)) throw ProcessingError("the writer produced no file");
    SyncFile(tmp);
    std::error_code ec;
    fs::rename(tmp, target, ec);
    if (ec) throw ProcessingError("rename failed: " + ec.message());
  } catch (const std::exception& e) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw ProcessingError("cannot write " + path + ": " + e.what());
  }
}

void WriteTextAtomically(const std::string& path, const std::string& contents) {
  WriteAtomically(path, [&](const std::string& tmp) {
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw ProcessingError(std::strerror(errno));
    const size_t n = std::fwrite(contents.data(), 1, contents.size(), f);
    const int write_errno = errno;
    const bool closed = std::fclose(f) == 0;
    if (n != contents.size()) throw ProcessingError(std::strerror(write_errno));
    if (!closed) throw ProcessingError(std::strerror(errno));
  });
}

}  // namespace reefmesh
