// The packs of kernels/simd.hpp (8 doubles, 16 floats) against the scalar
// operations, lane by lane and bit for bit, on values where a wrong
// instruction shows (signed zeros, infinities, NaN, halves for floor,
// denormals); the record transpose; the float pack's rounding from and
// widening to doubles. tests/CMakeLists.txt also builds this file without
// the intrinsics (unit_simd_portable), so the portable packs pass the same.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "kernels/simd.hpp"

using namespace spheroshear;

namespace {

const double kInf = std::numeric_limits<double>::infinity();
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kValues[] = {0.0,  -0.0,  1.0,   -1.0,  0.5,  -0.5, 2.5,    -2.5, 1e-310, -1e-310,
                          3.75, -7.25, 1e300, -1e300, kInf, -kInf, kNaN, 0.1,  -0.3,   123456.5};
constexpr int kCount = sizeof(kValues) / sizeof(kValues[0]);

std::uint64_t bits(double v) { return std::bit_cast<std::uint64_t>(v); }

Vd8 pack_of(int first) {
  double t[8];
  for (int l = 0; l < 8; ++l) t[l] = kValues[(first + l) % kCount];
  return Vd8::load(t);
}
double value_of(int first, int l) { return kValues[(first + l) % kCount]; }

// Every operation on every pair of value lists: the bits of the scalar's.
TEST(Simd, PackOperationsAreTheScalarOnesLaneByLane) {
  for (int a0 = 0; a0 < kCount; ++a0) {
    for (int b0 = 0; b0 < kCount; b0 += 3) {
      const Vd8 a = pack_of(a0), b = pack_of(b0);
      const Vd8 sum = a + b, diff = a - b, prod = a * b, quot = a / b, neg = -a;
      const Vd8 root = vsqrt(a), mag = vfabs(a), fl = vfloor(a);
      const Md8 lt = a < b, le = a <= b, gt = a > b, ge = a >= b;
      const Vd8 sel = select(lt, a, b);
      for (int l = 0; l < 8; ++l) {
        const double x = value_of(a0, l), y = value_of(b0, l);
        EXPECT_EQ(bits(sum[l]), bits(x + y)) << x << " + " << y;
        EXPECT_EQ(bits(diff[l]), bits(x - y)) << x << " - " << y;
        EXPECT_EQ(bits(prod[l]), bits(x * y)) << x << " * " << y;
        EXPECT_EQ(bits(quot[l]), bits(x / y)) << x << " / " << y;
        EXPECT_EQ(bits(neg[l]), bits(-x)) << "-" << x;
        EXPECT_EQ(bits(mag[l]), bits(std::fabs(x))) << x;
        EXPECT_EQ(bits(fl[l]), bits(std::floor(x))) << x;
        if (!std::isnan(x)) EXPECT_EQ(bits(root[l]), bits(std::sqrt(x))) << x;
        else EXPECT_TRUE(std::isnan(root[l]));
        EXPECT_EQ(lane(lt, l), x < y) << x << " < " << y;
        EXPECT_EQ(lane(le, l), x <= y) << x << " <= " << y;
        EXPECT_EQ(lane(gt, l), x > y) << x << " > " << y;
        EXPECT_EQ(lane(ge, l), x >= y) << x << " >= " << y;
        EXPECT_EQ(bits(sel[l]), bits(x < y ? x : y));
        EXPECT_EQ(bits(select(x < y, x, y)), bits(x < y ? x : y));
      }
    }
  }
}

TEST(Simd, MasksCombineLaneByLane) {
  const Md8 a = mask_bits(0b10110010u), b = mask_bits(0b01100110u);
  EXPECT_FALSE(any(mask_bits(0)));
  EXPECT_TRUE(any(mask_bits(0b10000000u)));
  for (int l = 0; l < 8; ++l) {
    const bool x = (0b10110010u >> l) & 1, y = (0b01100110u >> l) & 1;
    EXPECT_EQ(lane(a & b, l), x && y);
    EXPECT_EQ(lane(a | b, l), x || y);
    EXPECT_EQ(lane(!a, l), !x);
  }
}

// Field f of lane l is rec[4 j_l + f], for repeated and scattered j.
TEST(Simd, RecordsLoadAsFieldsPerLane) {
  std::vector<double> rec(4 * 40);
  for (std::size_t k = 0; k < rec.size(); ++k) rec[k] = 1000.0 * static_cast<double>(k / 4) + static_cast<double>(k % 4);
  const int j[8] = {39, 0, 7, 7, 21, 3, 38, 1};
  Vd8 f[4];
  load_records4(rec.data(), j, f[0], f[1], f[2], f[3]);
  for (int l = 0; l < 8; ++l)
    for (int k = 0; k < 4; ++k) EXPECT_EQ(f[k][l], rec[4 * j[l] + k]) << "lane " << l << " field " << k;
}

TEST(Simd, StoreWritesEveryLane) {
  const Vd8 a = pack_of(2);
  double out[8] = {};
  a.store(out);
  for (int l = 0; l < 8; ++l) EXPECT_EQ(bits(out[l]), bits(value_of(2, l)));
}


std::uint32_t fbits(float v) { return std::bit_cast<std::uint32_t>(v); }

// Float values where a wrong instruction shows, and doubles whose rounding
// to float is a tie, overflows, or falls below float's range.
const float kFloats[] = {0.0f,  -0.0f, 1.0f,   -1.0f,   0.5f,   -0.5f, 2.5f,  -2.5f, 1e-40f, -1e-40f,
                         3.75f, 1e30f, -1e30f, HUGE_VALF, -HUGE_VALF, NAN, 0.1f, -0.3f, 1.17549435e-38f, 7.0f};
constexpr int kFloatCount = sizeof(kFloats) / sizeof(kFloats[0]);

Vf16 fpack_of(int first) {
  float t[16];
  for (int l = 0; l < 16; ++l) t[l] = kFloats[(first + l) % kFloatCount];
  return Vf16::load(t);
}
float fvalue_of(int first, int l) { return kFloats[(first + l) % kFloatCount]; }

TEST(Simd, FloatPackOperationsAreTheScalarOnesLaneByLane) {
  for (int a0 = 0; a0 < kFloatCount; ++a0) {
    for (int b0 = 0; b0 < kFloatCount; b0 += 3) {
      const Vf16 a = fpack_of(a0), b = fpack_of(b0);
      const Vf16 sum = a + b, diff = a - b, prod = a * b, quot = a / b, neg = -a;
      const Vf16 root = vsqrt(a), mag = vfabs(a);
      const Mf16 lt = a < b, le = a <= b, gt = a > b, ge = a >= b;
      const Vf16 sel = select(lt, a, b);
      for (int l = 0; l < 16; ++l) {
        const float x = fvalue_of(a0, l), y = fvalue_of(b0, l);
        EXPECT_EQ(fbits(sum[l]), fbits(x + y)) << x << " + " << y;
        EXPECT_EQ(fbits(diff[l]), fbits(x - y)) << x << " - " << y;
        EXPECT_EQ(fbits(prod[l]), fbits(x * y)) << x << " * " << y;
        EXPECT_EQ(fbits(quot[l]), fbits(x / y)) << x << " / " << y;
        EXPECT_EQ(fbits(neg[l]), fbits(-x)) << "-" << x;
        EXPECT_EQ(fbits(mag[l]), fbits(std::fabs(x))) << x;
        if (!std::isnan(x)) EXPECT_EQ(fbits(root[l]), fbits(std::sqrt(x))) << x;
        else EXPECT_TRUE(std::isnan(root[l]));
        EXPECT_EQ(lane(lt, l), x < y) << x << " < " << y;
        EXPECT_EQ(lane(le, l), x <= y) << x << " <= " << y;
        EXPECT_EQ(lane(gt, l), x > y) << x << " > " << y;
        EXPECT_EQ(lane(ge, l), x >= y) << x << " >= " << y;
        EXPECT_EQ(fbits(sel[l]), fbits(x < y ? x : y));
        EXPECT_EQ(fbits(select(x < y, x, y)), fbits(x < y ? x : y));
      }
      const Mf16 both = lt & ge, either = lt | gt, neither = !(lt | ge);
      for (int l = 0; l < 16; ++l) {
        const float x = fvalue_of(a0, l), y = fvalue_of(b0, l);
        EXPECT_FALSE(lane(both, l));
        EXPECT_EQ(lane(either, l), x < y || x > y);
        EXPECT_EQ(lane(neither, l), std::isnan(x) || std::isnan(y));
      }
      EXPECT_EQ(any(lt), [&] {
        bool r = false;
        for (int l = 0; l < 16; ++l) r |= fvalue_of(a0, l) < fvalue_of(b0, l);
        return r;
      }());
    }
  }
}

// narrow puts lanes 0..7 from its first pack and 8..15 from its second, each
// rounded as static_cast<float>; widen(h) gives lanes 8 h .. 8 h + 7 back.
TEST(Simd, FloatPackRoundsFromAndWidensToDoubles) {
  const double extra[] = {1.0 + 0x1p-24, 1.0 + 0x1p-24 + 0x1p-52, 1.0 + 3 * 0x1p-24, 3.5e38, 1e-46, -1e-46,
                          0.1, 1.0 / 3};
  for (int a0 = 0; a0 < kCount; ++a0) {
    double lo[8], hi[8];
    for (int l = 0; l < 8; ++l) {
      lo[l] = value_of(a0, l);
      hi[l] = extra[(a0 + l) % 8];
    }
    const Vf16 f = narrow(Vd8::load(lo), Vd8::load(hi));
    for (int l = 0; l < 8; ++l) {
      EXPECT_EQ(fbits(f[l]), fbits(static_cast<float>(lo[l]))) << lo[l];
      EXPECT_EQ(fbits(f[l + 8]), fbits(static_cast<float>(hi[l]))) << hi[l];
    }
    const Vd8 w0 = widen(f, 0), w1 = widen(f, 1);
    for (int l = 0; l < 8; ++l) {
      if (std::isnan(f[l])) {
        EXPECT_TRUE(std::isnan(w0[l]));
      } else {
        EXPECT_EQ(bits(w0[l]), bits(static_cast<double>(f[l])));
      }
      EXPECT_EQ(bits(w1[l]), bits(static_cast<double>(f[l + 8])));
    }
  }
}

}  // namespace
