// The binary encoding shared by checkpoints (host/io/checkpoint.cpp) and the
// saved analysis state (host/analysis/analysis_state.cpp), so that both
// files spell numbers, lengths and payloads one way and are checked one way.
//
// Two levels:
//   ByteWriter / ByteReader   little-endian integers, doubles and floats as
//                             their IEEE-754 bit patterns (so -0.0, denormals
//                             and NaN payloads survive), u64-length-prefixed
//                             strings and double vectors; the reader checks
//                             every length against the bytes left.
//   SectionWriter / Sections  named, typed sections on top of them:
//                               u32 name length (1..kMaxSectionName), name,
//                               u32 type code (SectionType), u64 count,
//                               count * element-size payload bytes
//                             found by name, each once, with type and count
//                             checked on every lookup.
// A file's magic, version and checksum stay with its format: the formats
// differ there and the messages name them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace spheroshear {

class ByteWriter {
 public:
  void u16(std::uint16_t v) { put(v, 2); }
  void u32(std::uint32_t v) { put(v, 4); }
  void u64(std::uint64_t v) { put(v, 8); }
  void i64(std::int64_t v) { put(static_cast<std::uint64_t>(v), 8); }
  void f32(float v);
  void f64(double v);
  void raw(const void* p, std::size_t n) { buf_.append(static_cast<const char*>(p), n); }
  void f64s(const double* p, std::size_t n);
  void i32s(const std::int32_t* p, std::size_t n);
  // u64 length, then the bytes / the values.
  void str(std::string_view s) {
    u64(s.size());
    raw(s.data(), s.size());
  }
  void vec(const std::vector<double>& v) {
    u64(v.size());
    f64s(v.data(), v.size());
  }

  std::size_t size() const { return buf_.size(); }
  const std::string& bytes() const { return buf_; }
  std::string& buffer() { return buf_; }

 private:
  void put(std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) buf_.push_back(static_cast<char>(static_cast<unsigned char>(v >> (8 * i))));
  }
  std::string buf_;
};

// Reads [begin, end) of a buffer the caller keeps alive. `fail(what, pos)`
// is called with the field being read and the current offset when the rest
// is too short or a value is not what was expected; it must throw (the
// format's own error, naming its file).
class ByteReader {
 public:
  using Fail = std::function<void(const std::string& what, std::size_t pos)>;
  ByteReader(const void* data, std::size_t begin, std::size_t end, Fail on_fail)
      : p_(static_cast<const unsigned char*>(data)), pos_(begin), end_(end), fail_(std::move(on_fail)) {}

  std::uint16_t u16(const char* what) { return static_cast<std::uint16_t>(get(what, 2)); }
  std::uint32_t u32(const char* what) { return static_cast<std::uint32_t>(get(what, 4)); }
  std::uint64_t u64(const char* what) { return get(what, 8); }
  std::int64_t i64(const char* what) { return static_cast<std::int64_t>(get(what, 8)); }
  float f32(const char* what);
  double f64(const char* what);
  // n bytes as they are, advanced past.
  const unsigned char* take(const char* what, std::size_t n) {
    if (left() < n) fail(what);
    const unsigned char* q = p_ + pos_;
    pos_ += n;
    return q;
  }
  // A u64 count of elements of `elem` bytes that the rest can hold.
  std::uint64_t count(const char* what, std::size_t elem) {
    const std::uint64_t c = u64(what);
    if (c > left() / elem) fail(what);
    return c;
  }
  std::string str(const char* what) {
    const std::uint64_t c = count(what, 1);
    return std::string(reinterpret_cast<const char*>(take(what, static_cast<std::size_t>(c))),
                       static_cast<std::size_t>(c));
  }
  // A vector written by ByteWriter::vec that must hold `expect` values.
  std::vector<double> vec(const char* what, std::size_t expect);

  std::size_t pos() const { return pos_; }
  std::size_t end() const { return end_; }
  std::size_t left() const { return end_ - pos_; }
  [[noreturn]] void fail(const std::string& what) const;

 private:
  std::uint64_t get(const char* what, int bytes) {
    const unsigned char* q = take(what, static_cast<std::size_t>(bytes));
    std::uint64_t v = 0;
    for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | q[i];
    return v;
  }
  const unsigned char* p_;
  std::size_t pos_, end_;
  Fail fail_;
};

// Little-endian values from raw bytes (payloads of sections).
std::uint64_t load_le(const unsigned char* p, int bytes);
void load_f64s(const unsigned char* p, std::size_t n, double* out);

// ------------------------------------------------------------- sections ---

// Type codes of sections. A new one needs a new format version of every
// file that uses it: an older reader cannot know its element size, so it
// cannot skip the section.
enum SectionType : std::uint32_t { kSectionBytes = 1, kSectionInt32 = 2, kSectionInt64 = 3, kSectionFloat64 = 4 };
constexpr std::size_t kMaxSectionName = 255;
std::size_t section_element_size(std::uint32_t type);  // 0 for an unknown code
const char* section_type_name(std::uint32_t type);

class SectionWriter {
 public:
  explicit SectionWriter(ByteWriter& w) : w_(w) {}
  void bytes(std::string_view name, std::string_view s);
  void f64(std::string_view name, const std::vector<double>& v);
  void f64(std::string_view name, double d);  // a float64 section of one value
  void i64(std::string_view name, std::int64_t v);
  void i32(std::string_view name, const std::vector<std::int32_t>& v);
  void array(std::string_view name, const std::vector<double>& v) { f64(name, v); }
  void array(std::string_view name, const std::vector<std::int32_t>& v) { i32(name, v); }

 private:
  void header(std::string_view name, std::uint32_t type, std::size_t count);
  ByteWriter& w_;
};

// The sections of [begin, end) of a buffer the caller keeps alive, by name.
// `fail(message)` must throw; it gets messages such as "section 'x' is
// missing" or "section header at byte 40 is truncated" (offsets from the
// start of the buffer) for the caller to prefix with its file.
class Sections {
 public:
  using Fail = std::function<void(const std::string& message)>;
  Sections(const void* data, std::size_t begin, std::size_t end, Fail on_fail);

  std::string bytes(const char* name) const;
  std::int64_t i64(const char* name) const;  // an int64 section of one value
  double f64(const char* name) const;        // a float64 section of one value
  std::vector<double> f64_array(const char* name, std::uint64_t n) const;
  std::vector<std::int32_t> i32_array(const char* name, std::uint64_t n) const;
  void array(const char* name, std::uint64_t n, std::vector<double>& v) const { v = f64_array(name, n); }
  void array(const char* name, std::uint64_t n, std::vector<std::int32_t>& v) const { v = i32_array(name, n); }
  bool has(const char* name) const { return sections_.find(name) != sections_.end(); }
  [[noreturn]] void fail(const std::string& message) const;

 private:
  struct Section {
    std::uint32_t type;
    std::uint64_t count;
    const unsigned char* data;
  };
  static constexpr std::uint64_t kAnyCount = ~std::uint64_t{0};
  const Section& get(const char* name, std::uint32_t type, std::uint64_t count = kAnyCount) const;

  Fail fail_;
  std::map<std::string, Section, std::less<>> sections_;
};

}  // namespace spheroshear
