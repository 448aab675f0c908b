#include "host/io/sections.hpp"

#include <bit>
#include <cstring>
#include <stdexcept>

namespace spheroshear {

namespace {

// Arrays go through memcpy on little-endian hosts (every host this runs
// on), value by value elsewhere, with the same bytes either way.
constexpr bool kNativeLittle = std::endian::native == std::endian::little;

}  // namespace

std::uint64_t load_le(const unsigned char* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

void load_f64s(const unsigned char* p, std::size_t n, double* out) {
  if constexpr (kNativeLittle) {
    if (n > 0) std::memcpy(out, p, n * sizeof(double));  // memcpy(nullptr, ..., 0) is UB
  } else {
    for (std::size_t i = 0; i < n; ++i) out[i] = std::bit_cast<double>(load_le(p + 8 * i, 8));
  }
}

// ----------------------------------------------------------------- bytes ---

void ByteWriter::f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
void ByteWriter::f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }

void ByteWriter::f64s(const double* p, std::size_t n) {
  if constexpr (kNativeLittle) {
    raw(p, n * sizeof(double));
  } else {
    for (std::size_t i = 0; i < n; ++i) f64(p[i]);
  }
}

void ByteWriter::i32s(const std::int32_t* p, std::size_t n) {
  if constexpr (kNativeLittle) {
    raw(p, n * sizeof(std::int32_t));
  } else {
    for (std::size_t i = 0; i < n; ++i) u32(static_cast<std::uint32_t>(p[i]));
  }
}

float ByteReader::f32(const char* what) { return std::bit_cast<float>(u32(what)); }
double ByteReader::f64(const char* what) { return std::bit_cast<double>(u64(what)); }

std::vector<double> ByteReader::vec(const char* what, std::size_t expect) {
  const std::uint64_t c = count(what, sizeof(double));
  if (c != expect) fail(what);
  std::vector<double> v(static_cast<std::size_t>(c));
  load_f64s(take(what, v.size() * sizeof(double)), v.size(), v.data());
  return v;
}

void ByteReader::fail(const std::string& what) const {
  fail_(what, pos_);
  throw std::logic_error("ByteReader: the fail function returned");
}

// -------------------------------------------------------------- sections ---

std::size_t section_element_size(std::uint32_t type) {
  switch (type) {
    case kSectionBytes: return 1;
    case kSectionInt32: return 4;
    case kSectionInt64: return 8;
    case kSectionFloat64: return 8;
    default: return 0;
  }
}

const char* section_type_name(std::uint32_t type) {
  switch (type) {
    case kSectionBytes: return "bytes";
    case kSectionInt32: return "int32";
    case kSectionInt64: return "int64";
    case kSectionFloat64: return "float64";
    default: return "unknown";
  }
}

void SectionWriter::header(std::string_view name, std::uint32_t type, std::size_t count) {
  w_.u32(static_cast<std::uint32_t>(name.size()));
  w_.raw(name.data(), name.size());
  w_.u32(type);
  w_.u64(count);
}

void SectionWriter::bytes(std::string_view name, std::string_view s) {
  header(name, kSectionBytes, s.size());
  w_.raw(s.data(), s.size());
}

void SectionWriter::f64(std::string_view name, const std::vector<double>& v) {
  header(name, kSectionFloat64, v.size());
  w_.f64s(v.data(), v.size());
}

void SectionWriter::f64(std::string_view name, double d) {
  header(name, kSectionFloat64, 1);
  w_.f64(d);
}

void SectionWriter::i64(std::string_view name, std::int64_t v) {
  header(name, kSectionInt64, 1);
  w_.i64(v);
}

void SectionWriter::i32(std::string_view name, const std::vector<std::int32_t>& v) {
  header(name, kSectionInt32, v.size());
  w_.i32s(v.data(), v.size());
}

Sections::Sections(const void* data, std::size_t begin, std::size_t end, Fail on_fail)
    : fail_(std::move(on_fail)) {
  // Every length is checked against the bytes left before it is read, so
  // that each message can say which header is short; the reader's own
  // checks then never fire.
  ByteReader r(data, begin, end, [this](const std::string&, std::size_t pos) {
    this->fail("section header at byte " + std::to_string(pos) + " is truncated");
  });
  while (r.left() > 0) {
    const std::size_t start = r.pos();
    if (r.left() < 4) fail("section header at byte " + std::to_string(start) + " is truncated");
    const std::size_t len = r.u32("name length");
    if (len == 0 || len > kMaxSectionName)
      fail("section name length " + std::to_string(len) + " at byte " + std::to_string(start) + " is invalid");
    if (r.left() < len + 12) fail("section header at byte " + std::to_string(start) + " is truncated");
    std::string name(reinterpret_cast<const char*>(r.take("name", len)), len);
    const std::uint32_t type = r.u32("type");
    const std::uint64_t count = r.u64("count");
    const std::size_t es = section_element_size(type);
    if (es == 0)
      fail("section '" + name + "' has unknown type code " + std::to_string(type) + ", written by a newer version?");
    if (count > r.left() / es)
      fail("section '" + name + "' claims " + std::to_string(count) + " elements, more than the file holds");
    const unsigned char* payload = r.take("payload", static_cast<std::size_t>(count) * es);
    if (!sections_.emplace(name, Section{type, count, payload}).second)
      fail("section '" + name + "' appears more than once");
  }
}

void Sections::fail(const std::string& message) const {
  fail_(message);
  throw std::logic_error("Sections: the fail function returned");
}

const Sections::Section& Sections::get(const char* name, std::uint32_t type, std::uint64_t count) const {
  const auto it = sections_.find(name);
  if (it == sections_.end()) fail(std::string("section '") + name + "' is missing");
  const Section& s = it->second;
  if (s.type != type)
    fail(std::string("section '") + name + "' has type " + section_type_name(s.type) + ", expected " +
         section_type_name(type));
  if (count != kAnyCount && s.count != count)
    fail(std::string("section '") + name + "' has " + std::to_string(s.count) + " elements, expected " +
         std::to_string(count));
  return s;
}

std::string Sections::bytes(const char* name) const {
  const Section& s = get(name, kSectionBytes);
  return std::string(reinterpret_cast<const char*>(s.data), static_cast<std::size_t>(s.count));
}

std::int64_t Sections::i64(const char* name) const {
  return static_cast<std::int64_t>(load_le(get(name, kSectionInt64, 1).data, 8));
}

double Sections::f64(const char* name) const {
  return std::bit_cast<double>(load_le(get(name, kSectionFloat64, 1).data, 8));
}

std::vector<double> Sections::f64_array(const char* name, std::uint64_t n) const {
  const Section& s = get(name, kSectionFloat64, n);
  std::vector<double> v(static_cast<std::size_t>(n));
  load_f64s(s.data, v.size(), v.data());
  return v;
}

std::vector<std::int32_t> Sections::i32_array(const char* name, std::uint64_t n) const {
  const Section& s = get(name, kSectionInt32, n);
  std::vector<std::int32_t> v(static_cast<std::size_t>(n));
  for (std::size_t i = 0; i < v.size(); ++i)
    v[i] = static_cast<std::int32_t>(static_cast<std::uint32_t>(load_le(s.data + 4 * i, 4)));
  return v;
}

}  // namespace spheroshear
