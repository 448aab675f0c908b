// The number types a kernel body is written over: a scalar (double, float,
// with bool as its mask) where a GPU thread, a Kokkos launcher or a test
// runs it, and packs where the CPU launchers run several pairs at once
// (kernels/forces.hpp PairForceKernel::pack): 8 doubles (Vd8, mask Md8), or
// 16 floats (Vf16, mask Mf16) for mixed precision. The contact geometry and laws
// are written once against the operations below (arithmetic, comparisons,
// select, vsqrt, vfabs, vfloor), so the scalar and pack versions are one
// source.
//
// Every pack operation is the IEEE operation of each lane (no FMA: the
// project builds with -ffp-contract=off, and no operation here fuses), so a
// lane gives the bits of the scalar body on its values. With AVX-512 the
// pack is one __m512d; elsewhere an array of 8 that g++ vectorises as it can
// (the same bits). The pack types are CPU-only: nothing in a target region
// names them.
#pragma once

#include <cmath>
#include <cstdint>
#include <type_traits>

#include "kernels/portability.hpp"

#if defined(__AVX512F__) && !defined(SPHEROSHEAR_NO_INTRINSICS)
#include <immintrin.h>
#define SPHEROSHEAR_AVX512 1
#endif

namespace spheroshear {

SPH_DECLARE_TARGET

// Scalars: the body's operations are the ones it always used.
SPH_FN double select(bool m, double a, double b) { return m ? a : b; }
SPH_FN float select(bool m, float a, float b) { return m ? a : b; }
SPH_FN double vsqrt(double v) { return std::sqrt(v); }
SPH_FN float vsqrt(float v) { return std::sqrt(v); }
SPH_FN double vfabs(double v) { return std::fabs(v); }
SPH_FN float vfabs(float v) { return std::fabs(v); }
SPH_FN double vfloor(double v) { return std::floor(v); }

SPH_END_DECLARE_TARGET

// Whether a number type is a scalar (the branch codes, integer counts and
// early exits of a body exist only there).
template <class V>
inline constexpr bool is_scalar_v = std::is_arithmetic_v<V>;

// The mask type of a number type: what its comparisons return.
template <class V>
using MaskOf = decltype(V{} < V{});

#if defined(SPHEROSHEAR_AVX512)

struct Md8 {
  __mmask8 m;
  friend Md8 operator&(Md8 a, Md8 b) { return {static_cast<__mmask8>(a.m & b.m)}; }
  friend Md8 operator|(Md8 a, Md8 b) { return {static_cast<__mmask8>(a.m | b.m)}; }
  friend Md8 operator!(Md8 a) { return {static_cast<__mmask8>(~a.m)}; }
};
SPH_FN bool any(Md8 a) { return a.m != 0; }
SPH_FN bool lane(Md8 a, int l) { return (a.m >> l) & 1; }

struct Vd8 {
  __m512d v;
  Vd8() : v(_mm512_setzero_pd()) {}
  Vd8(__m512d x) : v(x) {}
  Vd8(double x) : v(_mm512_set1_pd(x)) {}  // broadcast: Real(1), k * ly
  static Vd8 load(const double* p) { return _mm512_loadu_pd(p); }
  void store(double* p) const { _mm512_storeu_pd(p, v); }
  friend Vd8 operator+(Vd8 a, Vd8 b) { return _mm512_add_pd(a.v, b.v); }
  friend Vd8 operator-(Vd8 a, Vd8 b) { return _mm512_sub_pd(a.v, b.v); }
  friend Vd8 operator*(Vd8 a, Vd8 b) { return _mm512_mul_pd(a.v, b.v); }
  friend Vd8 operator/(Vd8 a, Vd8 b) { return _mm512_div_pd(a.v, b.v); }
  // The sign bit flipped, as a scalar negation.
  friend Vd8 operator-(Vd8 a) {
    return _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(a.v), _mm512_set1_epi64(INT64_MIN)));
  }
  Vd8& operator+=(Vd8 b) { return *this = *this + b; }
  Vd8& operator-=(Vd8 b) { return *this = *this - b; }
  // Ordered, non-signalling: false for a NaN lane, as the scalar comparisons.
  friend Md8 operator<(Vd8 a, Vd8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_LT_OQ)}; }
  friend Md8 operator<=(Vd8 a, Vd8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_LE_OQ)}; }
  friend Md8 operator>(Vd8 a, Vd8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_GT_OQ)}; }
  friend Md8 operator>=(Vd8 a, Vd8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_GE_OQ)}; }
  double operator[](int l) const {
    alignas(64) double t[8];
    _mm512_store_pd(t, v);
    return t[l];
  }
};
SPH_FN Vd8 select(Md8 m, Vd8 a, Vd8 b) { return _mm512_mask_blend_pd(m.m, b.v, a.v); }
// The masked forms with all lanes set: the unmasked ones start from an
// undefined vector that g++ 12 warns about once inlined.
SPH_FN Vd8 vsqrt(Vd8 a) { return _mm512_mask_sqrt_pd(a.v, 0xff, a.v); }
SPH_FN Vd8 vfabs(Vd8 a) { return _mm512_abs_pd(a.v); }
SPH_FN Vd8 vfloor(Vd8 a) {
  return _mm512_mask_roundscale_pd(a.v, 0xff, a.v, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
}
SPH_FN Md8 mask_bits(unsigned bits) { return {static_cast<__mmask8>(bits)}; }

// Eight records of 4 doubles (32 bytes, at rec + 4 j_l) as four packs: field
// f of lane l is rec[4 j_l + f]. Eight 256-bit loads and six permutes.
SPH_FN void load_records4(const double* rec, const int* j, Vd8& f0, Vd8& f1, Vd8& f2, Vd8& f3) {
  auto pair = [&](int a, int b) {
    const __m512d first = _mm512_castpd256_pd512(_mm256_loadu_pd(rec + 4L * j[a]));
    return _mm512_mask_insertf64x4(first, 0xff, first, _mm256_loadu_pd(rec + 4L * j[b]), 1);
  };
  const __m512d r01 = pair(0, 1), r23 = pair(2, 3), r45 = pair(4, 5), r67 = pair(6, 7);
  // (f0 f1 of lanes 0..3), then of lanes 4..7; the same for f2 f3.
  const __m512i lo = _mm512_set_epi64(13, 9, 5, 1, 12, 8, 4, 0);
  const __m512i hi = _mm512_set_epi64(15, 11, 7, 3, 14, 10, 6, 2);
  const __m512d a01 = _mm512_permutex2var_pd(r01, lo, r23), b01 = _mm512_permutex2var_pd(r45, lo, r67);
  const __m512d a23 = _mm512_permutex2var_pd(r01, hi, r23), b23 = _mm512_permutex2var_pd(r45, hi, r67);
  const __m512i first = _mm512_set_epi64(11, 10, 9, 8, 3, 2, 1, 0);
  const __m512i second = _mm512_set_epi64(15, 14, 13, 12, 7, 6, 5, 4);
  f0 = _mm512_permutex2var_pd(a01, first, b01);
  f1 = _mm512_permutex2var_pd(a01, second, b01);
  f2 = _mm512_permutex2var_pd(a23, first, b23);
  f3 = _mm512_permutex2var_pd(a23, second, b23);
}

// out[2 l] = a[l], out[2 l + 1] = b[l]: two 512-bit stores.
SPH_FN void store_interleaved(double* out, Vd8 a, Vd8 b) {
  const __m512i first = _mm512_set_epi64(11, 3, 10, 2, 9, 1, 8, 0);
  const __m512i second = _mm512_set_epi64(15, 7, 14, 6, 13, 5, 12, 4);
  _mm512_storeu_pd(out, _mm512_permutex2var_pd(a.v, first, b.v));
  _mm512_storeu_pd(out + 8, _mm512_permutex2var_pd(a.v, second, b.v));
}

struct Mf16 {
  __mmask16 m;
  friend Mf16 operator&(Mf16 a, Mf16 b) { return {static_cast<__mmask16>(a.m & b.m)}; }
  friend Mf16 operator|(Mf16 a, Mf16 b) { return {static_cast<__mmask16>(a.m | b.m)}; }
  friend Mf16 operator!(Mf16 a) { return {static_cast<__mmask16>(~a.m)}; }
};
SPH_FN bool any(Mf16 a) { return a.m != 0; }
SPH_FN bool lane(Mf16 a, int l) { return (a.m >> l) & 1; }

struct Vf16 {
  __m512 v;
  Vf16() : v(_mm512_setzero_ps()) {}
  Vf16(__m512 x) : v(x) {}
  Vf16(float x) : v(_mm512_set1_ps(x)) {}
  static Vf16 load(const float* p) { return _mm512_loadu_ps(p); }
  void store(float* p) const { _mm512_storeu_ps(p, v); }
  friend Vf16 operator+(Vf16 a, Vf16 b) { return _mm512_add_ps(a.v, b.v); }
  friend Vf16 operator-(Vf16 a, Vf16 b) { return _mm512_sub_ps(a.v, b.v); }
  friend Vf16 operator*(Vf16 a, Vf16 b) { return _mm512_mul_ps(a.v, b.v); }
  friend Vf16 operator/(Vf16 a, Vf16 b) { return _mm512_div_ps(a.v, b.v); }
  friend Vf16 operator-(Vf16 a) {
    return _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(a.v), _mm512_set1_epi32(INT32_MIN)));
  }
  Vf16& operator+=(Vf16 b) { return *this = *this + b; }
  Vf16& operator-=(Vf16 b) { return *this = *this - b; }
  friend Mf16 operator<(Vf16 a, Vf16 b) { return {_mm512_cmp_ps_mask(a.v, b.v, _CMP_LT_OQ)}; }
  friend Mf16 operator<=(Vf16 a, Vf16 b) { return {_mm512_cmp_ps_mask(a.v, b.v, _CMP_LE_OQ)}; }
  friend Mf16 operator>(Vf16 a, Vf16 b) { return {_mm512_cmp_ps_mask(a.v, b.v, _CMP_GT_OQ)}; }
  friend Mf16 operator>=(Vf16 a, Vf16 b) { return {_mm512_cmp_ps_mask(a.v, b.v, _CMP_GE_OQ)}; }
  float operator[](int l) const {
    alignas(64) float t[16];
    _mm512_store_ps(t, v);
    return t[l];
  }
};
SPH_FN Vf16 select(Mf16 m, Vf16 a, Vf16 b) { return _mm512_mask_blend_ps(m.m, b.v, a.v); }
SPH_FN Vf16 vsqrt(Vf16 a) { return _mm512_mask_sqrt_ps(a.v, 0xffff, a.v); }
SPH_FN Vf16 vfabs(Vf16 a) { return _mm512_abs_ps(a.v); }

// Lanes 0..7 from lo, 8..15 from hi, each rounded to float as static_cast
// rounds (the current rounding mode, to nearest).
SPH_FN Vf16 narrow(Vd8 lo, Vd8 hi) {
  // The masked conversions, as vsqrt: the unmasked ones start from an
  // undefined vector that g++ 12 warns about.
  const __m256 l8 = _mm512_mask_cvtpd_ps(_mm256_setzero_ps(), 0xff, lo.v);
  const __m256 h8 = _mm512_mask_cvtpd_ps(_mm256_setzero_ps(), 0xff, hi.v);
  const __m512d l = _mm512_castps_pd(_mm512_castps256_ps512(l8));
  return _mm512_castpd_ps(_mm512_mask_insertf64x4(l, 0xff, l, _mm256_castps_pd(h8), 1));
}
// Lanes 8 h .. 8 h + 7 widened to double (exact).
SPH_FN Vd8 widen(Vf16 a, int h) {
  // Masked, as narrow (g++ 12's cast of the low half is an unmasked extract).
  const __m512d all = _mm512_castps_pd(a.v);
  const __m256d half = h == 0 ? _mm512_mask_extractf64x4_pd(_mm256_setzero_pd(), 0xf, all, 0)
                              : _mm512_mask_extractf64x4_pd(_mm256_setzero_pd(), 0xf, all, 1);
  return _mm512_mask_cvtps_pd(_mm512_setzero_pd(), 0xff, _mm256_castpd_ps(half));
}

#else  // portable packs: N lanes of T in an array, lane by lane

template <int N>
struct ArrayMask {
  bool m[N];
  friend ArrayMask operator&(ArrayMask a, ArrayMask b) {
    ArrayMask r;
    for (int l = 0; l < N; ++l) r.m[l] = a.m[l] & b.m[l];
    return r;
  }
  friend ArrayMask operator|(ArrayMask a, ArrayMask b) {
    ArrayMask r;
    for (int l = 0; l < N; ++l) r.m[l] = a.m[l] | b.m[l];
    return r;
  }
  friend ArrayMask operator!(ArrayMask a) {
    ArrayMask r;
    for (int l = 0; l < N; ++l) r.m[l] = !a.m[l];
    return r;
  }
};
template <int N>
inline bool any(ArrayMask<N> a) {
  bool r = false;
  for (int l = 0; l < N; ++l) r |= a.m[l];
  return r;
}
template <int N>
inline bool lane(ArrayMask<N> a, int l) { return a.m[l]; }

template <class T, int N>
struct ArrayPack {
  T v[N];
  ArrayPack() : v{} {}
  ArrayPack(T x) {
    for (T& e : v) e = x;
  }
  static ArrayPack load(const T* p) {
    ArrayPack r;
    for (int l = 0; l < N; ++l) r.v[l] = p[l];
    return r;
  }
  void store(T* p) const {
    for (int l = 0; l < N; ++l) p[l] = v[l];
  }
  template <class Op>
  static ArrayPack map(ArrayPack a, ArrayPack b, Op op) {
    ArrayPack r;
    for (int l = 0; l < N; ++l) r.v[l] = op(a.v[l], b.v[l]);
    return r;
  }
  template <class Op>
  static ArrayMask<N> test(ArrayPack a, ArrayPack b, Op op) {
    ArrayMask<N> r;
    for (int l = 0; l < N; ++l) r.m[l] = op(a.v[l], b.v[l]);
    return r;
  }
  friend ArrayPack operator+(ArrayPack a, ArrayPack b) { return map(a, b, [](T x, T y) { return x + y; }); }
  friend ArrayPack operator-(ArrayPack a, ArrayPack b) { return map(a, b, [](T x, T y) { return x - y; }); }
  friend ArrayPack operator*(ArrayPack a, ArrayPack b) { return map(a, b, [](T x, T y) { return x * y; }); }
  friend ArrayPack operator/(ArrayPack a, ArrayPack b) { return map(a, b, [](T x, T y) { return x / y; }); }
  friend ArrayPack operator-(ArrayPack a) { return map(a, a, [](T x, T) { return -x; }); }
  ArrayPack& operator+=(ArrayPack b) { return *this = *this + b; }
  ArrayPack& operator-=(ArrayPack b) { return *this = *this - b; }
  friend ArrayMask<N> operator<(ArrayPack a, ArrayPack b) { return test(a, b, [](T x, T y) { return x < y; }); }
  friend ArrayMask<N> operator<=(ArrayPack a, ArrayPack b) { return test(a, b, [](T x, T y) { return x <= y; }); }
  friend ArrayMask<N> operator>(ArrayPack a, ArrayPack b) { return test(a, b, [](T x, T y) { return x > y; }); }
  friend ArrayMask<N> operator>=(ArrayPack a, ArrayPack b) { return test(a, b, [](T x, T y) { return x >= y; }); }
  T operator[](int l) const { return v[l]; }
};
template <class T, int N>
inline ArrayPack<T, N> select(ArrayMask<N> m, ArrayPack<T, N> a, ArrayPack<T, N> b) {
  ArrayPack<T, N> r;
  for (int l = 0; l < N; ++l) r.v[l] = m.m[l] ? a.v[l] : b.v[l];
  return r;
}
template <class T, int N>
inline ArrayPack<T, N> vsqrt(ArrayPack<T, N> a) {
  return ArrayPack<T, N>::map(a, a, [](T x, T) { return std::sqrt(x); });
}
template <class T, int N>
inline ArrayPack<T, N> vfabs(ArrayPack<T, N> a) {
  return ArrayPack<T, N>::map(a, a, [](T x, T) { return std::fabs(x); });
}

using Md8 = ArrayMask<8>;
using Vd8 = ArrayPack<double, 8>;
using Mf16 = ArrayMask<16>;
using Vf16 = ArrayPack<float, 16>;

inline Vd8 vfloor(Vd8 a) { return Vd8::map(a, a, [](double x, double) { return std::floor(x); }); }
inline Md8 mask_bits(unsigned bits) {
  Md8 r;
  for (int l = 0; l < 8; ++l) r.m[l] = (bits >> l) & 1;
  return r;
}

inline void load_records4(const double* rec, const int* j, Vd8& f0, Vd8& f1, Vd8& f2, Vd8& f3) {
  for (int l = 0; l < 8; ++l) {
    const double* r = rec + 4L * j[l];
    f0.v[l] = r[0];
    f1.v[l] = r[1];
    f2.v[l] = r[2];
    f3.v[l] = r[3];
  }
}

inline void store_interleaved(double* out, Vd8 a, Vd8 b) {
  for (int l = 0; l < 8; ++l) {
    out[2 * l] = a.v[l];
    out[2 * l + 1] = b.v[l];
  }
}

inline Vf16 narrow(Vd8 lo, Vd8 hi) {
  Vf16 r;
  for (int l = 0; l < 8; ++l) {
    r.v[l] = static_cast<float>(lo.v[l]);
    r.v[l + 8] = static_cast<float>(hi.v[l]);
  }
  return r;
}
inline Vd8 widen(Vf16 a, int h) {
#if defined(__GNUC__)
  // g++ 12 -O3 folds the vectorised (double)(float)x of narrow then widen
  // into x, dropping the rounding (tests/unit_simd.cpp, in this portable
  // build); an empty asm that may change `a` hides where its lanes came from.
  asm("" : "+m"(a));
#endif
  Vd8 r;
  for (int l = 0; l < 8; ++l) r.v[l] = static_cast<double>(a.v[8 * h + l]);
  return r;
}

#endif

inline constexpr int kLanes = 8;  // of a Vd8: the grain of a vectorised loop's shares

// The pack of a precision (double: Vd8, float: Vf16) and how it is made
// from and taken back to packs of doubles: the records, the minimum image
// and the slots stay double, the contact runs in the pack's precision.
template <class Real>
struct PackOf;
template <>
struct PackOf<double> {
  using type = Vd8;
  static constexpr int halves = 1;  // packs of 8 doubles per pack
  static Vd8 from(const Vd8* h) { return h[0]; }
  static Vd8 part(Vd8 a, int) { return a; }
};
template <>
struct PackOf<float> {
  using type = Vf16;
  static constexpr int halves = 2;
  static Vf16 from(const Vd8* h) { return narrow(h[0], h[1]); }
  static Vd8 part(Vf16 a, int h) { return widen(a, h); }
};

}  // namespace spheroshear
