// The abstraction a synthesis built: one of the modes (docs/abstraction-modes.md), held as one
// std::variant so that a new mode is one more alternative. Code that works on any mode visits it
// (std::visit with a generic lambda, or Overloaded for the members that differ by mode); code
// that needs one mode asks for it with built_as<T>, which refuses (Error, internal) any other.
#pragma once

#include <variant>

#include "common/abstraction/abstraction.hpp"
#include "common/abstraction/block_abstraction.hpp"
#include "common/core/error.hpp"
#include "common/abstraction/separable_abstraction.hpp"
#include "common/abstraction/snapped_abstraction.hpp"

namespace mlsr {

// Default: an empty exact abstraction (nothing built yet).
using BuiltAbstraction = std::variant<Abstraction, SeparableAbstraction, SnappedAbstraction, BlockAbstraction>;

// The alternatives of a visit by mode: Overloaded{[](const Abstraction&) {…}, [](const auto&) {…}}.
template <class... F>
struct Overloaded : F... {
  using F::operator()...;
};
template <class... F>
Overloaded(F...) -> Overloaded<F...>;

// The built abstraction as mode T; an Error (internal) when another mode was built.
template <class T>
const T& built_as(const BuiltAbstraction& built) {
  const T* a = std::get_if<T>(&built);
  ensure(a != nullptr, "the synthesis built another abstraction mode than the one asked for");
  return *a;
}

}  // namespace mlsr
