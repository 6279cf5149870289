#pragma once
// String names for enum options, so that YAML, JSON and the CLI share one spelling.
//
// An enum opts in with an ADL-visible function in its own namespace:
//   constexpr std::span<const EnumName<Method>> EnumNames(Method);

#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace reefmesh {

template <typename E>
struct EnumName {
  E value;
  const char* name;
};

template <typename E>
concept NamedEnum = std::is_enum_v<E> && requires(E e) { EnumNames(e); };

template <NamedEnum E>
std::string EnumToString(E value) {
  for (const auto& entry : EnumNames(E{})) {
    if (entry.value == value) return entry.name;
  }
  return "<invalid " + std::to_string(static_cast<int>(value)) + ">";
}

template <NamedEnum E>
std::optional<E> EnumFromString(std::string_view name) {
  for (const auto& entry : EnumNames(E{})) {
    if (name == entry.name) return entry.value;
  }
  return std::nullopt;
}

// "a|b|c", for error messages and --help.
template <NamedEnum E>
std::string EnumAllowed() {
  std::string out;
  for (const auto& entry : EnumNames(E{})) {
    if (!out.empty()) out += "|";
    out += entry.name;
  }
  return out;
}

}  // namespace reefmesh
