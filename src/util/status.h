#pragma once
// Error and status types shared by every layer.
//
// Library code reports broken input and broken contracts with exceptions (InputError,
// ProcessingError) and per-item outcomes with status enums; it never exits the process.

#include <stdexcept>
#include <string>
#include <utility>

namespace reefmesh {

// The user can fix this before running again: bad option, bad config, missing or invalid input
// file, invalid calibration. The CLI maps it to exit code 2.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
};

// A failure while processing valid input: a write that fails, an internal error. Exit code 1.
class ProcessingError : public std::runtime_error {
 public:
  explicit ProcessingError(const std::string& message) : std::runtime_error(message) {}
};

// Result of an Options::Check(): ok, or a message that names the bad key and value.
class Status {
 public:
  Status() = default;
  static Status Ok() { return Status(); }
  static Status Invalid(std::string message) { return Status(std::move(message)); }
  bool ok() const { return message_.empty(); }
  const std::string& message() const { return message_; }
  // Prefixes the key path of the section that holds the checked options ("enhance.clahe.").
  Status WithPrefix(const std::string& prefix) const {
    return ok() ? *this : Status(prefix + message_);
  }
  // Throws InputError when not ok.
  void ThrowIfInvalid() const {
    if (!ok()) throw InputError(message_);
  }

 private:
  explicit Status(std::string message) : message_(std::move(message)) {}
  std::string message_;
};

}  // namespace reefmesh
