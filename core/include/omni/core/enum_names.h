#pragma once
// An enum's names, for options (OptionsYaml*Visitor::Enum), flags and messages: one table per
// enum, read both ways.
#include <cstddef>
#include <string>
#include <string_view>

#include "omni/core/status.h"

namespace omni {

template <typename E>
struct EnumName {
  E value;
  const char* name;
};

// The name of `value` ("?" for a value the table lacks).
template <typename E, size_t N>
const char* EnumToString(E value, const EnumName<E> (&names)[N]) {
  for (const EnumName<E>& n : names) {
    if (n.value == value) return n.name;
  }
  return "?";
}

// The value named `name`; an error listing the names otherwise.
template <typename E, size_t N>
Result<E> EnumFromString(std::string_view name, const EnumName<E> (&names)[N]) {
  std::string list;
  for (size_t i = 0; i < N; ++i) {
    if (names[i].name == name) return names[i].value;
    list += (i == 0 ? "" : i + 1 == N ? " or " : ", ") + std::string(names[i].name);
  }
  return InvalidArgumentError("'" + std::string(name) + "' is not " + list);
}

}  // namespace omni
