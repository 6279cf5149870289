#pragma once
// Helpers for Options::Check(): each returns a Status naming the key, the value and what is
// allowed, in the style "clip_limit = 1.5: must be in [0, 1]".

#include <cmath>
#include <sstream>
#include <string>

#include "util/status.h"

namespace reefmesh {

template <typename T>
std::string FormatValue(const T& value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

template <typename T>
Status CheckRange(const char* key, T value, T lo, T hi) {
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) {
      return Status::Invalid(std::string(key) + " = " + FormatValue(value) + ": must be finite");
    }
  }
  if (value < lo || value > hi) {
    return Status::Invalid(std::string(key) + " = " + FormatValue(value) + ": must be in [" +
                           FormatValue(lo) + ", " + FormatValue(hi) + "]");
  }
  return Status::Ok();
}

template <typename T>
Status CheckPositive(const char* key, T value) {
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) {
      return Status::Invalid(std::string(key) + " = " + FormatValue(value) + ": must be finite");
    }
  }
  if (!(value > T(0))) {
    return Status::Invalid(std::string(key) + " = " + FormatValue(value) + ": must be > 0");
  }
  return Status::Ok();
}

template <typename T>
Status CheckAtLeast(const char* key, T value, T lo) {
  if (!(value >= lo)) {
    return Status::Invalid(std::string(key) + " = " + FormatValue(value) +
                           ": must be >= " + FormatValue(lo));
  }
  return Status::Ok();
}

// An odd integer (window and block sides).
inline Status CheckOdd(const char* key, int value) {
  if (value % 2 == 0) {
    return Status::Invalid(std::string(key) + " = " + FormatValue(value) + ": must be odd");
  }
  return Status::Ok();
}

// Returns the first failing status, or Ok. Usage: return FirstError({CheckRange(...), ...});
inline Status FirstError(std::initializer_list<Status> statuses) {
  for (const Status& s : statuses) {
    if (!s.ok()) return s;
  }
  return Status::Ok();
}

}  // namespace reefmesh
