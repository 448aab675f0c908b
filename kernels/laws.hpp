// The contact laws (seed Sec. II; units k_e = 1) and the one choice among
// them. With delta = 1 - r/d, d = R_i + R_j (docs/model.md, Contacts):
//   harmonic: U = delta^2 / 2,        |F| = delta / d
//   hertz:    U = 2 delta^(5/2) / 5,  |F| = delta^(3/2) / d
// The geometry that turns |F| into forces and torques is kernels/contact.hpp.
//
// A law is an empty struct today: its constants (the exponent) are those of
// the model and are written into eval, so the Hertz force is delta sqrt(delta)
// rather than a pow of a run-time exponent. with_contact_law hands the kernels
// a law *value*, so a law that needs parameters gets data members, is built
// from them in its case below, and eval becomes a const member.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <stdexcept>

#include "kernels/portability.hpp"
#include "kernels/simd.hpp"

namespace spheroshear {

// physics.contact. Enumerators take the default values 0, 1, ... (the count
// below relies on it). Every enumerator is in kAllContactLaws, in order.
enum class ContactLaw { Harmonic, Hertz };
inline constexpr std::array kAllContactLaws{ContactLaw::Harmonic, ContactLaw::Hertz};

SPH_DECLARE_TARGET

// eval takes the precision Real (double or float) as a template parameter;
// every constant is Real(...), so the double instantiation does exactly the
// operations it always did and the float one stays in float (mixed precision).
struct HarmonicLaw {
  static constexpr ContactLaw kind = ContactLaw::Harmonic;
  static constexpr const char* name = "harmonic";  // the scene's name
  template <class Real>
  static SPH_FN void eval(Real delta, Real inv_d, Real& fmag, Real& energy) {
    fmag = delta * inv_d;
    energy = Real(0.5) * delta * delta;
  }
};

struct HertzLaw {
  static constexpr ContactLaw kind = ContactLaw::Hertz;
  static constexpr const char* name = "hertz";
  template <class Real>
  static SPH_FN void eval(Real delta, Real inv_d, Real& fmag, Real& energy) {
    const Real root = vsqrt(delta);
    fmag = delta * root * inv_d;
    energy = Real(0.4) * delta * delta * root;
  }
};

SPH_END_DECLARE_TARGET

// The one place a ContactLaw becomes a law: returns f(law) for the law of
// `law`. The engine's kernel table (host/engine/engine.cpp pick_kernels), the serial
// reference and the scene's names all go through it. No default branch:
// with -Werror=switch (cmake/Flags.cmake) an enumerator without its case does
// not compile. Host code only (it throws for a value no enumerator has).
template <class F>
constexpr decltype(auto) with_contact_law(ContactLaw law, F&& f) {
  switch (law) {
    case ContactLaw::Harmonic: return f(HarmonicLaw{});
    case ContactLaw::Hertz: return f(HertzLaw{});
  }
  throw std::invalid_argument("not a contact law");
}

namespace detail {
// Whether a value is an enumerator (a switch without default, so a new
// enumerator must be added here to compile), for the count below.
constexpr bool is_contact_law(ContactLaw law) {
  switch (law) {
    case ContactLaw::Harmonic:
    case ContactLaw::Hertz: return true;
  }
  return false;
}
constexpr std::size_t contact_law_count() {
  std::size_t n = 0;
  while (is_contact_law(static_cast<ContactLaw>(n))) ++n;
  return n;
}
constexpr bool contact_laws_listed_in_order() {
  for (std::size_t i = 0; i < kAllContactLaws.size(); ++i) {
    if (kAllContactLaws[i] != static_cast<ContactLaw>(i)) return false;
    // The case of each enumerator builds the law of that enumerator.
    if (with_contact_law(kAllContactLaws[i], [](auto l) { return decltype(l)::kind; }) != kAllContactLaws[i])
      return false;
  }
  return true;
}
}  // namespace detail

static_assert(kAllContactLaws.size() == detail::contact_law_count(),
              "kAllContactLaws must list every ContactLaw enumerator");
static_assert(detail::contact_laws_listed_in_order(),
              "kAllContactLaws out of order, or a case of with_contact_law builds another law");

}  // namespace spheroshear
