// The roofline probe's number types (bench/roofline.hpp): its pair bodies are
// written once, generic over V, and run as V = double (the list build, the
// scalar fallback) or V = V8, eight doubles in one AVX-512 register. Only
// what the bodies use: arithmetic, comparisons to masks, selects, sqrt,
// fabs, min, max. Exact sqrt and division (no reciprocal estimates).
#pragma once

#include <cmath>
#include <cstdint>

#if defined(__AVX512F__)
// g++ 12 reports its own intrinsics' _mm512_undefined_pd as maybe
// uninitialised where they are inlined (fixed in g++ 13).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#define SPH_ROOFLINE_POP_DIAGNOSTIC
#endif
#include <immintrin.h>
#endif

namespace spheroshear::roofline {

// The scalar type: masks are bool.
inline double select(bool m, double a, double b) { return m ? a : b; }
inline bool any(bool m) { return m; }
inline double vmin(double a, double b) { return a < b ? a : b; }
inline double vmax(double a, double b) { return a > b ? a : b; }
inline double vsqrt(double a) { return std::sqrt(a); }
inline double vabs(double a) { return std::fabs(a); }

#if defined(__AVX512F__)
inline constexpr bool kSimd = true;

struct M8 {
  __mmask8 m;
};
inline M8 operator&(M8 a, M8 b) { return {static_cast<__mmask8>(a.m & b.m)}; }
inline M8 operator|(M8 a, M8 b) { return {static_cast<__mmask8>(a.m | b.m)}; }
inline bool any(M8 a) { return a.m != 0; }

struct V8 {
  __m512d v;
  V8() = default;
  V8(__m512d x) : v(x) {}
  V8(double x) : v(_mm512_set1_pd(x)) {}
};
inline V8 operator+(V8 a, V8 b) { return _mm512_add_pd(a.v, b.v); }
inline V8 operator-(V8 a, V8 b) { return _mm512_sub_pd(a.v, b.v); }
inline V8 operator*(V8 a, V8 b) { return _mm512_mul_pd(a.v, b.v); }
inline V8 operator/(V8 a, V8 b) { return _mm512_div_pd(a.v, b.v); }
inline V8 operator-(V8 a) { return _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(a.v), _mm512_set1_epi64(INT64_MIN))); }
inline M8 operator<(V8 a, V8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_LT_OQ)}; }
inline M8 operator<=(V8 a, V8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_LE_OQ)}; }
inline M8 operator>(V8 a, V8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_GT_OQ)}; }
inline M8 operator>=(V8 a, V8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_GE_OQ)}; }
inline M8 operator==(V8 a, V8 b) { return {_mm512_cmp_pd_mask(a.v, b.v, _CMP_EQ_OQ)}; }
inline V8 select(M8 m, V8 a, V8 b) { return _mm512_mask_blend_pd(m.m, b.v, a.v); }
inline V8 vmin(V8 a, V8 b) { return _mm512_min_pd(a.v, b.v); }
inline V8 vmax(V8 a, V8 b) { return _mm512_max_pd(a.v, b.v); }
inline V8 vsqrt(V8 a) { return _mm512_sqrt_pd(a.v); }
inline V8 vabs(V8 a) { return _mm512_abs_pd(a.v); }

// Eight 32-byte records (four doubles each) at p[i0..i7] -> the four fields
// as vectors, lane l from record l: 256-bit loads and an in-register
// transpose (insert, unpack, 128-bit shuffles), no gather instruction.
inline void load4x8(const double* p, const int* idx, V8& f0, V8& f1, V8& f2, V8& f3) {
  auto rec = [&](int l) { return _mm256_load_pd(p + 4 * static_cast<long>(idx[l])); };
  const __m512d a0 = _mm512_insertf64x4(_mm512_castpd256_pd512(rec(0)), rec(2), 1);
  const __m512d a1 = _mm512_insertf64x4(_mm512_castpd256_pd512(rec(1)), rec(3), 1);
  const __m512d a2 = _mm512_insertf64x4(_mm512_castpd256_pd512(rec(4)), rec(6), 1);
  const __m512d a3 = _mm512_insertf64x4(_mm512_castpd256_pd512(rec(5)), rec(7), 1);
  const __m512d t0 = _mm512_unpacklo_pd(a0, a1);  // f0 of 0 1, f2 of 0 1, f0 of 2 3, f2 of 2 3
  const __m512d t1 = _mm512_unpackhi_pd(a0, a1);
  const __m512d t2 = _mm512_unpacklo_pd(a2, a3);
  const __m512d t3 = _mm512_unpackhi_pd(a2, a3);
  f0 = _mm512_shuffle_f64x2(t0, t2, 0x88);
  f2 = _mm512_shuffle_f64x2(t0, t2, 0xDD);
  f1 = _mm512_shuffle_f64x2(t1, t3, 0x88);
  f3 = _mm512_shuffle_f64x2(t1, t3, 0xDD);
}

// Eight 64-byte records (eight doubles) -> the first seven fields as vectors:
// 512-bit loads and an 8 x 8 transpose.
inline void load8x8(const double* p, const int* idx, V8 (&f)[7]) {
  __m512d r[8];
  for (int l = 0; l < 8; ++l) r[l] = _mm512_load_pd(p + 8 * static_cast<long>(idx[l]));
  __m512d t[8];
  for (int l = 0; l < 4; ++l) {
    t[2 * l] = _mm512_unpacklo_pd(r[2 * l], r[2 * l + 1]);      // fields 0 2 4 6 of 2l, 2l+1
    t[2 * l + 1] = _mm512_unpackhi_pd(r[2 * l], r[2 * l + 1]);  // fields 1 3 5 7
  }
  // u[.]: (fields k, k+4) of records 0-3, then of 4-7
  const __m512d u04a = _mm512_shuffle_f64x2(t[0], t[2], 0x88), u04b = _mm512_shuffle_f64x2(t[4], t[6], 0x88);
  const __m512d u26a = _mm512_shuffle_f64x2(t[0], t[2], 0xDD), u26b = _mm512_shuffle_f64x2(t[4], t[6], 0xDD);
  const __m512d u15a = _mm512_shuffle_f64x2(t[1], t[3], 0x88), u15b = _mm512_shuffle_f64x2(t[5], t[7], 0x88);
  const __m512d u37a = _mm512_shuffle_f64x2(t[1], t[3], 0xDD), u37b = _mm512_shuffle_f64x2(t[5], t[7], 0xDD);
  f[0] = _mm512_shuffle_f64x2(u04a, u04b, 0x88);
  f[4] = _mm512_shuffle_f64x2(u04a, u04b, 0xDD);
  f[2] = _mm512_shuffle_f64x2(u26a, u26b, 0x88);
  f[6] = _mm512_shuffle_f64x2(u26a, u26b, 0xDD);
  f[1] = _mm512_shuffle_f64x2(u15a, u15b, 0x88);
  f[5] = _mm512_shuffle_f64x2(u15a, u15b, 0xDD);
  f[3] = _mm512_shuffle_f64x2(u37a, u37b, 0x88);
}
#else
inline constexpr bool kSimd = false;
#endif

}  // namespace spheroshear::roofline

#if defined(SPH_ROOFLINE_POP_DIAGNOSTIC)
#pragma GCC diagnostic pop
#undef SPH_ROOFLINE_POP_DIAGNOSTIC
#endif
