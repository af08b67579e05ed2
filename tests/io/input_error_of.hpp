#pragma once
/// The message of the InputError that `f` throws, or "(no InputError)": for tests that check what
/// a reader says about bad input.

#include <string>

#include "semfuse/core/error.hpp"

namespace semfuse::io::testing {

template <typename F>
std::string input_error_of(const F& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

}  // namespace semfuse::io::testing
