// LD_PRELOAD shim for tests of `reefmesh` as a subprocess: simulates a full disk without a
// privileged tmpfs or loop mount, and slows file renames so that a test can kill a run mid-way.
//   REEFMESH_TEST_DISK_BUDGET_BYTES=N  write/writev/pwrite/fwrite to regular files fail with
//                                      ENOSPC once N bytes have been written in all (libstdc++
//                                      streams use writev for large writes).
//   REEFMESH_TEST_RENAME_DELAY_MS=N    every rename() first sleeps N ms.
// Standard streams and pipes are never limited, so the command's messages still get out.
#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#include <atomic>

namespace {

std::atomic<long long> g_written{0};

long long EnvNumber(const char* name) {
  const char* value = getenv(name);
  return value ? atoll(value) : -1;
}

bool IsRegularFile(int fd) {
  struct stat st;
  return fd > 2 && fstat(fd, &st) == 0 && S_ISREG(st.st_mode);
}

// Bytes of a request of `n` that still fit in the budget (n when unlimited).
size_t Allowance(int fd, size_t n) {
  const long long budget = EnvNumber("REEFMESH_TEST_DISK_BUDGET_BYTES");
  if (budget < 0 || !IsRegularFile(fd)) return n;
  const long long before = g_written.fetch_add(static_cast<long long>(n));
  if (before >= budget) return 0;
  return before + static_cast<long long>(n) <= budget ? n : static_cast<size_t>(budget - before);
}

template <typename F>
F Real(const char* name) {
  return reinterpret_cast<F>(dlsym(RTLD_NEXT, name));
}

}  // namespace

extern "C" {

ssize_t write(int fd, const void* buf, size_t n) {
  static const auto real_write = Real<ssize_t (*)(int, const void*, size_t)>("write");
  const size_t allowed = Allowance(fd, n);
  if (allowed == 0 && n > 0) {
    errno = ENOSPC;
    return -1;
  }
  return real_write(fd, buf, allowed);
}

ssize_t writev(int fd, const iovec* iov, int count) {
  static const auto real_writev = Real<ssize_t (*)(int, const iovec*, int)>("writev");
  size_t n = 0;
  for (int i = 0; i < count; ++i) n += iov[i].iov_len;
  if (Allowance(fd, n) < n) {  // all or nothing: simpler than a partial vector write
    errno = ENOSPC;
    return -1;
  }
  return real_writev(fd, iov, count);
}

ssize_t pwrite(int fd, const void* buf, size_t n, off_t offset) {
  static const auto real_pwrite = Real<ssize_t (*)(int, const void*, size_t, off_t)>("pwrite");
  if (Allowance(fd, n) < n) {
    errno = ENOSPC;
    return -1;
  }
  return real_pwrite(fd, buf, n, offset);
}

size_t fwrite(const void* buf, size_t size, size_t count, FILE* f) {
  static const auto real_fwrite = Real<size_t (*)(const void*, size_t, size_t, FILE*)>("fwrite");
  if (size == 0 || count == 0) return 0;
  const size_t allowed = Allowance(fileno(f), size * count) / size;
  const size_t done = allowed > 0 ? real_fwrite(buf, size, allowed, f) : 0;
  if (done < count) errno = ENOSPC;
  return done;
}

int rename(const char* from, const char* to) {
  static const auto real_rename = Real<int (*)(const char*, const char*)>("rename");
  const long long delay_ms = EnvNumber("REEFMESH_TEST_RENAME_DELAY_MS");
  if (delay_ms > 0) {
    const timespec t = {static_cast<time_t>(delay_ms / 1000), (delay_ms % 1000) * 1000000L};
    nanosleep(&t, nullptr);
  }
  return real_rename(from, to);
}

}  // extern "C"
