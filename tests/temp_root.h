#pragma once
// A scratch folder per test process under the system temp directory, removed when the test
// program exits (ctest runs each case as its own process, so cases never share one).
#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace reefmesh::testing {

// `<tmp>/<prefix>_<pid>`, created on first use; removed at exit. One per process: the first
// call's prefix names it.
inline const std::filesystem::path& ProcessTempRoot(const std::string& prefix) {
  struct Root {
    std::filesystem::path path;
    ~Root() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Root root{std::filesystem::temp_directory_path() /
                         (prefix + "_" + std::to_string(::getpid()))};
  std::filesystem::create_directories(root.path);
  return root.path;
}

}  // namespace reefmesh::testing
