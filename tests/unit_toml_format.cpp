// The TOML formatter (host/scene/toml_format.hpp) that the resolved scene and
// the sweep expansion share: floats read back bit for bit and as floats, with
// the shortest digits, in both exponent spellings; non-finite values; strings
// with every control character read back as they were; the UTF-8 check.
#include "host/scene/toml_format.hpp"

#include <gtest/gtest.h>
#include <toml++/toml.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>

namespace spheroshear {
namespace {

// `text` as the value of a one-key TOML document.
toml::table parse_value(const std::string& text) {
  return toml::parse("v = " + text + "\n");
}

// Reads toml_float(x) back with toml++: it must be a float with x's bits.
void expect_float_round_trip(double x) {
  const std::string text = toml_float(x);
  SCOPED_TRACE(text);
  const toml::table t = parse_value(text);
  const toml::node* v = t.get("v");
  ASSERT_NE(v, nullptr);
  ASSERT_TRUE(v->is_floating_point()) << "not a TOML float";
  const double back = v->as_floating_point()->get();
  if (std::isnan(x)) {
    EXPECT_TRUE(std::isnan(back));
  } else {
    EXPECT_EQ(std::bit_cast<std::uint64_t>(back), std::bit_cast<std::uint64_t>(x));
  }
}

TEST(TomlFloat, SpellingOfTheResolvedScene) {
  EXPECT_EQ(toml_float(10.0), "10.0");
  EXPECT_EQ(toml_float(0.0), "0.0");
  EXPECT_EQ(toml_float(-0.0), "-0.0");
  EXPECT_EQ(toml_float(0.905), "0.905");
  EXPECT_EQ(toml_float(1e-5), "1e-5");
  EXPECT_EQ(toml_float(2e-3), "0.002");
  EXPECT_EQ(toml_float(1e6), "1e6");
  EXPECT_EQ(toml_float(1e20), "1e20");
  EXPECT_EQ(toml_float(-2.5e-300), "-2.5e-300");
  EXPECT_EQ(toml_float(std::numeric_limits<double>::denorm_min()), "5e-324");
  EXPECT_EQ(toml_float(std::nan("")), "nan");
  EXPECT_EQ(toml_float(std::numeric_limits<double>::infinity()), "inf");
  EXPECT_EQ(toml_float(-std::numeric_limits<double>::infinity()), "-inf");
}

// The sweep's spelling: to_chars' exponent, otherwise the same text.
TEST(TomlFloat, ToCharsExponentSpelling) {
  EXPECT_EQ(toml_float_to_chars_exponent(2.0), "2.0");
  EXPECT_EQ(toml_float_to_chars_exponent(1e-5), "1e-05");
  EXPECT_EQ(toml_float_to_chars_exponent(1e5), "1e+05");
  EXPECT_EQ(toml_float_to_chars_exponent(0.85), "0.85");
  EXPECT_EQ(toml_float_to_chars_exponent(-std::numeric_limits<double>::infinity()), "-inf");
  std::mt19937_64 rng(3);
  for (int k = 0; k < 20000; ++k) {
    const double x = std::bit_cast<double>(rng());
    if (std::isnan(x)) continue;
    const std::string t = toml_float_to_chars_exponent(x);
    if (t.find('e') == std::string::npos) {
      EXPECT_EQ(t, toml_float(x));
    }
    const toml::table back = parse_value(t);
    ASSERT_TRUE(back.get("v")->is_floating_point()) << t;
    EXPECT_EQ(std::bit_cast<std::uint64_t>(back.get("v")->as_floating_point()->get()),
              std::bit_cast<std::uint64_t>(x)) << t;
  }
}

TEST(TomlFloat, ReadsBackExactlyAndAsAFloat) {
  for (const double x : {0.0, -0.0, 1.0, -1.0, 10.0, 100.0, 1e5, 1e15, 1e16, 1e21, 1e22, 1e300,
                         0.1, 1e-4, 1e-5, 1.5e-7, std::numeric_limits<double>::max(),
                         std::numeric_limits<double>::min(),
                         std::numeric_limits<double>::denorm_min(), std::nan(""),
                         std::numeric_limits<double>::infinity(),
                         -std::numeric_limits<double>::infinity()})
    expect_float_round_trip(x);
  std::mt19937_64 rng(7);
  for (int k = 0; k < 20000; ++k) {
    const double x = std::bit_cast<double>(rng());
    if (std::isnan(x)) continue;
    expect_float_round_trip(x);
  }
}

// The shortest text: the significant digits of std::to_chars' shortest
// scientific form, except where the integer written out in full is no
// longer than that form (to_chars then prints all its digits, as for
// 136742926958265417728 = 1.3674292695826542e+20).
TEST(TomlFloat, ShortestDigits) {
  // Significant digits: those of the mantissa less leading and trailing zeros.
  auto digits = [](const std::string& s) {
    std::string d;
    for (const char c : s.substr(0, s.find('e')))
      if (c >= '0' && c <= '9') d += c;
    const auto b = d.find_first_not_of('0');
    if (b == std::string::npos) return std::size_t{0};
    return d.find_last_not_of('0') - b + 1;
  };
  std::mt19937_64 rng(11);
  for (int k = 0; k < 20000; ++k) {
    const double x = std::bit_cast<double>(rng());
    if (!std::isfinite(x) || x == 0) continue;
    char buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific);
    const std::string sci(buf, r.ptr);
    const std::string t = toml_float(x);
    if (t.find('e') != std::string::npos || std::fabs(x) < 1e16)
      EXPECT_EQ(digits(t), digits(sci)) << t << " vs " << sci;
    else
      EXPECT_LE(t.size(), sci.size() + 2) << t << " vs " << sci;
  }
  EXPECT_EQ(shortest(0.1), "0.1");
  EXPECT_EQ(shortest(1e-5), "1e-05");
  EXPECT_EQ(shortest(40.0), "40");
}

TEST(TomlString, EscapesAndReadsBack) {
  EXPECT_EQ(toml_string(""), "\"\"");
  EXPECT_EQ(toml_string("a\"b\\c"), "\"a\\\"b\\\\c\"");
  EXPECT_EQ(toml_string("\b\t\n\f\r"), "\"\\b\\t\\n\\f\\r\"");
  EXPECT_EQ(toml_string(std::string("\x01\x1f\x7f", 3)), "\"\\u0001\\u001F\\u007F\"");
  EXPECT_EQ(toml_string(std::string(1, '\0')), "\"\\u0000\"");
  EXPECT_EQ(toml_string("runs/\xc3\xa9t\xc3\xa9"), "\"runs/\xc3\xa9t\xc3\xa9\"");
  // Every ASCII character, control characters included, reads back as it was.
  std::string all;
  for (int c = 0; c < 0x80; ++c) all += static_cast<char>(c);
  const toml::table t = parse_value(toml_string(all));
  ASSERT_TRUE(t.get("v") && t.get("v")->is_string());
  EXPECT_EQ(t.get("v")->as_string()->get(), all);
}

TEST(TomlString, Utf8Check) {
  EXPECT_TRUE(valid_utf8(""));
  EXPECT_TRUE(valid_utf8("plain ascii"));
  EXPECT_TRUE(valid_utf8("\xc3\xa9"));           // U+00E9
  EXPECT_TRUE(valid_utf8("\xf4\x8f\xbf\xbf"));   // U+10FFFF
  EXPECT_FALSE(valid_utf8("\xc3"));              // cut short
  EXPECT_FALSE(valid_utf8("\xc0\xaf"));          // overlong
  EXPECT_FALSE(valid_utf8("\xed\xa0\x80"));      // surrogate
  EXPECT_FALSE(valid_utf8("\xf4\x90\x80\x80"));  // past U+10FFFF
  EXPECT_FALSE(valid_utf8("\xff"));
}

}  // namespace
}  // namespace spheroshear
