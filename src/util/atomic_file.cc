#include "util/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "util/status.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

std::string TempPathFor(const fs::path& target) {
  static std::atomic<unsigned> counter{0};
  const std::string stem = ".tmp-" + std::to_string(getpid()) + "-" + std::to_string(counter++) +
                           "-" + target.stem().string();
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

}  // namespace

void WriteAtomically(const std::string& path, const std::function<void(const std::string&)>& write) {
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
