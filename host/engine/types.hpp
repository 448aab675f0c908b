// The engine's choices that a scene names: the integrator (Method, with its
// one switch with_method) and the pair kernel's precision. They belong to the
// engine, which knows nothing of scenes; host/scene includes them to parse
// and write their names (to_string there).
#pragma once

#include <stdexcept>

#include "kernels/laws.hpp"  // ContactLaw, kAllContactLaws: the enum lives with its laws

namespace spheroshear {

// Precision of the pair force kernel: Double everywhere, or Mixed (contact
// geometry and law in float, accumulation and everything else in double).
enum class Precision { Double, Mixed };
enum class Method { Euler, Heun, Adaptive };

// The one choice of integrator: returns f(tag) for the method's tag. The
// engine (Engine::step) and the serial reference (reference_step) each give
// f an overload per tag, so a method without its step there does not
// compile; no default branch, so with -Werror=switch (cmake/Flags.cmake) an
// enumerator without its case here does not compile either.
struct EulerMethod {};
struct HeunMethod {};
struct AdaptiveMethod {};
template <class F>
decltype(auto) with_method(Method m, F&& f) {
  switch (m) {
    case Method::Euler: return f(EulerMethod{});
    case Method::Heun: return f(HeunMethod{});
    case Method::Adaptive: return f(AdaptiveMethod{});
  }
  throw std::invalid_argument("not an integrator method");
}

}  // namespace spheroshear
