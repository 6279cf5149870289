#pragma once
// Atomic file output: write to a temporary file beside the target, then rename over it, so a
// failed or interrupted run never leaves a partial file under the final name.

#include <functional>
#include <string>

namespace reefmesh {

// Calls `write(tmp_path)` with a temporary path in the target's directory that keeps the
// target's extension (so writers that pick a format by extension work), then renames it to
// `path`. If `write` throws or the rename fails, the temporary file is removed and a
// ProcessingError naming `path` and the reason is thrown.
void WriteAtomically(const std::string& path, const std::function<void(const std::string&)>& write);

// Removes the temporary files WriteAtomically left under `dir` (recursively) when its process
// died mid-write (kill -9, power cut): those whose writer process no longer exists. Files of a
// process still running (another run writing there) are kept. Returns how many were removed.
int RemoveStaleTemporaries(const std::string& dir);

// Writes `contents` to `path` atomically (fsync before rename).
void WriteTextAtomically(const std::string& path, const std::string& contents);

}  // namespace reefmesh
