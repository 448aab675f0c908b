// The binary encoding shared by checkpoints and the analysis state
// (host/io/sections.hpp): exact bytes, round trips of every kind of value,
// and a clear error for every way a buffer can be short or mis-tagged. The
// bytes are pinned here because both file formats are these bytes: a change
// to the encoder would make old checkpoints unreadable.
#include "host/io/sections.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace spheroshear {
namespace {

struct Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

ByteReader reader(const std::string& buf, std::size_t begin = 0) {
  return ByteReader(buf.data(), begin, buf.size(), [](const std::string& what, std::size_t pos) {
    throw Failure(what + " at " + std::to_string(pos));
  });
}

Sections sections(const std::string& buf, std::size_t begin = 0) {
  return Sections(buf.data(), begin, buf.size(), [](const std::string& message) { throw Failure(message); });
}

// The message of the Failure that f throws ("" when it throws none).
template <class F>
std::string failure(F&& f) {
  try {
    f();
  } catch (const Failure& e) {
    return e.what();
  }
  return "";
}

std::string hex(const std::string& s) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (unsigned char c : s) {
    out += digits[c >> 4];
    out += digits[c & 15];
  }
  return out;
}

TEST(ByteWriter, WritesLittleEndianBitPatterns) {
  ByteWriter w;
  w.u16(0x0102);
  w.u32(0x01020304);
  w.u64(0x0102030405060708ull);
  w.i64(-2);
  w.f64(1.0);
  w.f32(-0.0f);
  w.str("ab");
  w.vec({-0.0});
  EXPECT_EQ(hex(w.bytes()),
            "0201"
            "04030201"
            "0807060504030201"
            "feffffffffffffff"
            "000000000000f03f"
            "00000080"
            "0200000000000000" "6162"
            "0100000000000000" "0000000000000080");
}

TEST(ByteReader, RoundTripsEveryValueBitForBit) {
  const double nan_payload = std::bit_cast<double>(std::uint64_t{0x7ff80000deadbeefULL});
  const std::vector<double> v = {-0.0, std::numeric_limits<double>::denorm_min(), nan_payload,
                                 -std::numeric_limits<double>::infinity()};
  std::string with_nul("x\0y", 3);
  ByteWriter w;
  w.u16(65535);
  w.u32(0xdeadbeef);
  w.u64(~std::uint64_t{0});
  w.i64(std::numeric_limits<std::int64_t>::min());
  w.f32(std::numeric_limits<float>::denorm_min());
  w.f64(nan_payload);
  w.str(with_nul);
  w.vec(v);
  w.vec({});
  ByteReader r = reader(w.bytes());
  EXPECT_EQ(r.u16("a"), 65535);
  EXPECT_EQ(r.u32("b"), 0xdeadbeefu);
  EXPECT_EQ(r.u64("c"), ~std::uint64_t{0});
  EXPECT_EQ(r.i64("d"), std::numeric_limits<std::int64_t>::min());
  EXPECT_EQ(std::bit_cast<std::uint32_t>(r.f32("e")),
            std::bit_cast<std::uint32_t>(std::numeric_limits<float>::denorm_min()));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(r.f64("f")), std::bit_cast<std::uint64_t>(nan_payload));
  EXPECT_EQ(r.str("g"), with_nul);
  const std::vector<double> back = r.vec("h", v.size());
  ASSERT_EQ(back.size(), v.size());
  for (std::size_t i = 0; i < v.size(); ++i)
    EXPECT_EQ(std::bit_cast<std::uint64_t>(back[i]), std::bit_cast<std::uint64_t>(v[i])) << i;
  EXPECT_TRUE(r.vec("i", 0).empty());
  EXPECT_EQ(r.left(), 0u);
}

TEST(ByteReader, ShortBufferNamesTheFieldAndOffset) {
  ByteWriter w;
  w.u32(7);
  const std::string buf = w.bytes().substr(0, 3);
  EXPECT_EQ(failure([&] { reader(buf).u32("version"); }), "version at 0");
  EXPECT_EQ(failure([&] { reader(w.bytes()).u64("count"); }), "count at 0");
}

TEST(ByteReader, LengthsBeyondTheBufferAreRefused) {
  ByteWriter w;
  w.u64(1000);  // claims 1000 bytes / doubles that are not there
  w.raw("abc", 3);
  EXPECT_EQ(failure([&] { reader(w.bytes()).str("name"); }), "name at 8");
  EXPECT_EQ(failure([&] { reader(w.bytes()).vec("sums", 1000); }), "sums at 8");
  EXPECT_EQ(failure([&] { reader(w.bytes()).count("rows", 40); }), "rows at 8");
}

TEST(ByteReader, VectorOfAnotherLengthIsRefused) {
  ByteWriter w;
  w.vec({1, 2, 3});
  EXPECT_EQ(failure([&] { reader(w.bytes()).vec("map", 2); }), "map at 8");
}

TEST(ByteReader, StartsAtItsOffset) {
  ByteWriter w;
  w.raw("HEAD", 4);
  w.u32(5);
  ByteReader r = reader(w.bytes(), 4);
  EXPECT_EQ(r.u32("v"), 5u);
  EXPECT_EQ(r.pos(), 8u);
}

// Five sections of every type; `ends` gets the offset where each one ends.
std::string sample_sections(std::vector<std::size_t>* ends = nullptr) {
  ByteWriter w;
  SectionWriter s(w);
  auto end = [&] {
    if (ends) ends->push_back(w.size());
  };
  s.bytes("text", std::string("a\0b", 3));
  end();
  s.i64("count", -5);
  end();
  s.f64("one", 0.25);
  end();
  s.f64("many", std::vector<double>{1.5, -0.0});
  end();
  s.i32("ids", std::vector<std::int32_t>{std::numeric_limits<std::int32_t>::min(), 7});
  end();
  return w.bytes();
}

TEST(Sections, WriteTheDocumentedLayout) {
  ByteWriter w;
  SectionWriter(w).i64("n", 3);
  // u32 name length, name, u32 type code 3 (int64), u64 count 1, the value.
  EXPECT_EQ(hex(w.bytes()), "01000000" "6e" "03000000" "0100000000000000" "0300000000000000");
}

TEST(Sections, RoundTripByName) {
  const std::string buf = sample_sections();
  const Sections d = sections(buf);
  EXPECT_EQ(d.bytes("text"), std::string("a\0b", 3));
  EXPECT_EQ(d.i64("count"), -5);
  EXPECT_EQ(d.f64("one"), 0.25);
  const std::vector<double> many = d.f64_array("many", 2);
  EXPECT_EQ(many[0], 1.5);
  EXPECT_TRUE(std::signbit(many[1]));
  EXPECT_EQ(d.i32_array("ids", 2), (std::vector<std::int32_t>{std::numeric_limits<std::int32_t>::min(), 7}));
  EXPECT_TRUE(d.has("ids"));
  EXPECT_FALSE(d.has("absent"));
}

TEST(Sections, LookupsNameWhatIsWrong) {
  const std::string buf = sample_sections();
  const Sections d = sections(buf);
  EXPECT_EQ(failure([&] { d.i64("absent"); }), "section 'absent' is missing");
  EXPECT_EQ(failure([&] { d.i64("one"); }), "section 'one' has type float64, expected int64");
  EXPECT_EQ(failure([&] { d.bytes("ids"); }), "section 'ids' has type int32, expected bytes");
  EXPECT_EQ(failure([&] { d.f64_array("many", 3); }), "section 'many' has 2 elements, expected 3");
  EXPECT_EQ(failure([&] { d.f64("many"); }), "section 'many' has 2 elements, expected 1");
}

TEST(Sections, EveryTruncationIsRefusedClearly) {
  std::vector<std::size_t> ends;
  const std::string buf = sample_sections(&ends);
  for (std::size_t cut = 1; cut < buf.size(); ++cut) {
    const std::string msg = failure([&] { sections(buf.substr(0, cut)); });
    // A cut between two sections leaves a shorter, valid buffer.
    if (std::find(ends.begin(), ends.end(), cut) != ends.end()) {
      EXPECT_EQ(msg, "") << "cut at " << cut;
      continue;
    }
    EXPECT_TRUE(msg.find("is truncated") != std::string::npos ||
                msg.find("more than the file holds") != std::string::npos)
        << "cut at " << cut << ": '" << msg << "'";
  }
}

TEST(Sections, MistaggedHeadersAreRefused) {
  ByteWriter w;
  SectionWriter(w).i64("n", 3);
  std::string bad_type = w.bytes();
  bad_type[5] = 9;  // type code 9
  EXPECT_EQ(failure([&] { sections(bad_type); }),
            "section 'n' has unknown type code 9, written by a newer version?");
  std::string no_name = w.bytes();
  no_name[0] = 0;  // name length 0
  EXPECT_EQ(failure([&] { sections(no_name); }), "section name length 0 at byte 0 is invalid");
  std::string huge = w.bytes();
  huge[9] = 2;  // count 2: the value of a second element is not there
  EXPECT_EQ(failure([&] { sections(huge); }), "section 'n' claims 2 elements, more than the file holds");
  EXPECT_EQ(failure([&] { sections(w.bytes() + w.bytes()); }), "section 'n' appears more than once");
}

TEST(Sections, OffsetsCountFromTheStartOfTheBuffer) {
  ByteWriter w;
  w.raw("HEADER", 6);
  SectionWriter(w).i64("n", 3);
  w.raw("\x01\x00", 2);  // a header cut short
  EXPECT_EQ(failure([&] { sections(w.bytes(), 6); }), "section header at byte 31 is truncated");
}

}  // namespace
}  // namespace spheroshear
