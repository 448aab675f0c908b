// GSD trajectory files: the GSD file layer (version 2.0) and the hoomd schema.
//
// This module owns the byte layout of GSD files (256-byte header, index of
// 32-byte entries sorted by frame then name id, NUL-separated name list, raw
// chunk data) and the mapping between a GsdFrame and hoomd-schema chunks. It
// is written from the GSD specification (glotzerlab/gsd doc/file-layer.rst,
// doc/schema-hoomd.rst, doc/shapes.rst) so that gsd.hoomd, freud and OVITO
// read what it writes, and it reads files those tools write.
//
// Crash safety follows gsd.c's commit order: a frame's chunk data goes to the
// end of the file first and is synced, and only then do index entries point
// at it. Readers count frames from the index alone, so a process killed at
// any point leaves exactly the frames whose entries were written. A frame
// that adds chunk names or outgrows the index commits with one header write
// that switches to fresh copies of name list and index at the end of the
// file, so a torn write never leaves names without entries behind.
//
// gsd.hoomd 2.7 (Debian) cannot read a frame k >= 1 when some log/ chunk
// name exists in the file but neither in frame k nor in frame 0: keep the set
// of extras and log scalars the same from frame 0 on.
#include "host/io/gsd.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <unordered_map>

#include "host/base/errors.hpp"

namespace spheroshear {
namespace {

// Chunk payloads are stored in the writer's native byte order, and every
// known GSD file is little endian; a big-endian port would need byte swaps.
static_assert(std::endian::native == std::endian::little,
              "GSD files are little endian");

constexpr std::uint64_t kMagic = 0x65DF65DF65DF65DFULL;
constexpr std::uint64_t kHeaderBytes = 256;
constexpr std::uint64_t kEntryBytes = 32;
constexpr std::uint64_t kNameBlockBytes = 64;  // namelist size unit
constexpr std::uint64_t kInitialIndexEntries = 128;
constexpr std::uint64_t kInitialNamelistBytes = 1024;
constexpr std::uint16_t kNoId = 0xFFFF;  // gsd reserves it as "not found"

constexpr std::uint32_t make_version(std::uint32_t major, std::uint32_t minor) {
  return (major << 16) | minor;
}
constexpr std::uint32_t kFileVersion = make_version(2, 0);
// gsd.hoomd 2.x accepts hoomd schema versions in [1.0, 2.0) and writes 1.4.
constexpr std::uint32_t kSchemaVersion = make_version(1, 4);

enum GsdType : std::uint8_t {
  kUint8 = 1, kUint16, kUint32, kUint64, kInt8, kInt16, kInt32, kInt64,
  kFloat, kDouble,
};

std::uint64_t type_size(std::uint8_t type) {
  switch (type) {
    case kUint8: case kInt8: return 1;
    case kUint16: case kInt16: return 2;
    case kUint32: case kInt32: case kFloat: return 4;
    case kUint64: case kInt64: case kDouble: return 8;
    default: return 0;
  }
}

std::string type_name(std::uint8_t type) {
  static const char* const names[] = {"uint8", "uint16", "uint32", "uint64", "int8",
                                      "int16", "int32", "int64", "float32", "float64"};
  if (type >= kUint8 && type <= kDouble) return names[type - kUint8];
  return std::to_string(type) + " (unknown)";
}

// Chunk names of the schema and of this program's exact-restart extras.
const std::string kStep = "configuration/step";
const std::string kDimensions = "configuration/dimensions";
const std::string kBox = "configuration/box";
const std::string kN = "particles/N";
const std::string kPosition = "particles/position";
const std::string kOrientation = "particles/orientation";
const std::string kTypeid = "particles/typeid";
const std::string kTypes = "particles/types";
const std::string kTypeShapes = "particles/type_shapes";
const std::string kDiameter = "particles/diameter";
const std::string kLogPrefix = "log/";
const std::string kLogParticlesPrefix = "log/particles/";
const std::string kPositionF64 = "log/particles/position_f64";
const std::string kThetaF64 = "log/particles/theta_f64";
const std::string kBoxF64 = "log/configuration/box_f64";

bool is_reserved_log(const std::string& chunk) {
  return chunk == kPositionF64 || chunk == kThetaF64 || chunk == kBoxF64;
}

std::string errno_text() { return std::strerror(errno); }

[[noreturn]] void io_fail(const std::string& path, const std::string& what) {
  throw IoError("GSD file " + path + ": " + what);
}
[[noreturn]] void input_fail(const std::string& path, const std::string& what) {
  throw InputError("GSD file " + path + ": " + what);
}

// ---------------------------------------------------------------- raw I/O

class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  ~Fd() { reset(); }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  void reset(int fd = -1) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = fd;
  }

 private:
  int fd_;
};

void pwrite_all(int fd, const void* data, std::uint64_t size,
                std::uint64_t offset, const std::string& path,
                const std::string& what) {
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    ssize_t n = ::pwrite(fd, p, size, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) io_fail(path, "cannot write " + what + ": " + errno_text());
    p += n;
    size -= static_cast<std::uint64_t>(n);
    offset += static_cast<std::uint64_t>(n);
  }
}

// Returns the bytes read; fewer than asked only at end of file.
std::uint64_t pread_some(int fd, void* data, std::uint64_t size,
                         std::uint64_t offset, const std::string& path,
                         const std::string& what) {
  char* p = static_cast<char*>(data);
  std::uint64_t done = 0;
  while (done < size) {
    ssize_t n = ::pread(fd, p + done, size - done,
                        static_cast<off_t>(offset + done));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) io_fail(path, "cannot read " + what + ": " + errno_text());
    if (n == 0) break;
    done += static_cast<std::uint64_t>(n);
  }
  return done;
}

void sync_fd(int fd, const std::string& path) {
  if (::fsync(fd) != 0) io_fail(path, "fsync failed: " + errno_text());
}

// A new file's directory entry must reach the disk too, or a power loss can
// lose the whole file even though its contents were synced.
void sync_parent_dir(const std::string& path) {
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  Fd d(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (d.get() < 0) return;  // some file systems refuse; the data is synced
  ::fsync(d.get());
}

std::uint64_t file_size_of(int fd, const std::string& path) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) io_fail(path, "cannot stat: " + errno_text());
  if (!S_ISREG(st.st_mode)) io_fail(path, "not a regular file");
  return static_cast<std::uint64_t>(st.st_size);
}

// ------------------------------------------------------- on-disk structures

template <typename T>
void put(unsigned char* dst, T v) { std::memcpy(dst, &v, sizeof v); }
template <typename T>
T get(const unsigned char* src) {
  T v;
  std::memcpy(&v, src, sizeof v);
  return v;
}

struct Header {
  std::uint64_t index_location = 0;
  std::uint64_t index_allocated = 0;     // entries
  std::uint64_t namelist_location = 0;
  std::uint64_t namelist_blocks = 0;     // bytes / 64
  std::uint32_t schema_version = 0;
  std::uint32_t gsd_version = 0;
  std::string application;
  std::string schema;
};

std::array<unsigned char, kHeaderBytes> encode(const Header& h) {
  std::array<unsigned char, kHeaderBytes> b{};
  put(b.data() + 0, kMagic);
  put(b.data() + 8, h.index_location);
  put(b.data() + 16, h.index_allocated);
  put(b.data() + 24, h.namelist_location);
  put(b.data() + 32, h.namelist_blocks);
  put(b.data() + 40, h.schema_version);
  put(b.data() + 44, h.gsd_version);
  // 63 characters at most so the field stays NUL terminated.
  std::memcpy(b.data() + 48, h.application.data(),
              std::min<std::size_t>(h.application.size(), 63));
  std::memcpy(b.data() + 112, h.schema.data(),
              std::min<std::size_t>(h.schema.size(), 63));
  return b;
}

std::string fixed_string(const unsigned char* p, std::size_t n) {
  const char* c = reinterpret_cast<const char*>(p);
  return std::string(c, strnlen(c, n));
}

struct Entry {
  std::uint64_t frame = 0;
  std::uint64_t n = 0;  // rows
  std::uint64_t location = 0;
  std::uint32_t m = 0;  // columns
  std::uint16_t id = 0;
  std::uint8_t type = 0;
  std::uint8_t flags = 0;
};

void encode(const Entry& e, unsigned char* b) {
  std::memset(b, 0, kEntryBytes);
  put(b + 0, e.frame);
  put(b + 8, e.n);
  put(b + 16, static_cast<std::int64_t>(e.location));
  put(b + 24, e.m);
  put(b + 28, e.id);
  put(b + 30, e.type);
  put(b + 31, e.flags);
}

Entry decode_entry(const unsigned char* b) {
  Entry e;
  e.frame = get<std::uint64_t>(b + 0);
  e.n = get<std::uint64_t>(b + 8);
  e.location = static_cast<std::uint64_t>(get<std::int64_t>(b + 16));
  e.m = get<std::uint32_t>(b + 24);
  e.id = get<std::uint16_t>(b + 28);
  e.type = get<std::uint8_t>(b + 30);
  e.flags = get<std::uint8_t>(b + 31);
  return e;
}

std::uint64_t checked_mul(std::uint64_t a, std::uint64_t b, bool& ok) {
  std::uint64_t r = 0;
  if (__builtin_mul_overflow(a, b, &r)) ok = false;
  return r;
}
std::uint64_t checked_add(std::uint64_t a, std::uint64_t b, bool& ok) {
  std::uint64_t r = 0;
  if (__builtin_add_overflow(a, b, &r)) ok = false;
  return r;
}

// Everything a reader or an appending writer needs to know about a file.
struct Layout {
  Header header;
  std::uint64_t file_size = 0;
  std::vector<std::string> names;       // by id
  std::uint64_t namelist_used = 0;      // bytes in use (v2 files)
  std::vector<Entry> entries;           // committed, in file order
  std::uint64_t frames = 0;
  std::unordered_map<std::string, std::uint16_t> ids;
  std::map<std::pair<std::uint64_t, std::uint16_t>, std::size_t> by_key;

  const Entry* find(std::uint64_t frame, const std::string& name) const {
    auto id = ids.find(name);
    if (id == ids.end()) return nullptr;
    auto it = by_key.find({frame, id->second});
    return it == by_key.end() ? nullptr : &entries[it->second];
  }
};

Layout read_layout(int fd, const std::string& path) {
  Layout L;
  L.file_size = file_size_of(fd, path);
  if (L.file_size < kHeaderBytes)
    input_fail(path, "not a GSD file (shorter than the 256-byte header)");
  std::array<unsigned char, kHeaderBytes> hb{};
  if (pread_some(fd, hb.data(), kHeaderBytes, 0, path, "header") != kHeaderBytes)
    input_fail(path, "not a GSD file (header cut short)");
  if (get<std::uint64_t>(hb.data()) != kMagic)
    input_fail(path, "not a GSD file (bad magic number)");
  Header& h = L.header;
  h.index_location = get<std::uint64_t>(hb.data() + 8);
  h.index_allocated = get<std::uint64_t>(hb.data() + 16);
  h.namelist_location = get<std::uint64_t>(hb.data() + 24);
  h.namelist_blocks = get<std::uint64_t>(hb.data() + 32);
  h.schema_version = get<std::uint32_t>(hb.data() + 40);
  h.gsd_version = get<std::uint32_t>(hb.data() + 44);
  h.application = fixed_string(hb.data() + 48, 64);
  h.schema = fixed_string(hb.data() + 112, 64);
  const std::uint32_t v = h.gsd_version;
  const bool v1 = v < make_version(2, 0);
  if (!((v >= make_version(1, 0) && v < make_version(3, 0)) ||
        v == make_version(0, 3)))
    input_fail(path, "unsupported GSD file layer version " +
                         std::to_string(v >> 16) + "." +
                         std::to_string(v & 0xFFFF));

  bool ok = true;
  const std::uint64_t nl_bytes = checked_mul(h.namelist_blocks, kNameBlockBytes, ok);
  const std::uint64_t nl_end = checked_add(h.namelist_location, nl_bytes, ok);
  if (!ok || nl_bytes == 0 || nl_end > L.file_size)
    input_fail(path, "corrupt GSD file (name list lies outside the file)");
  std::vector<unsigned char> nl(nl_bytes);
  if (pread_some(fd, nl.data(), nl_bytes, h.namelist_location, path,
                 "name list") != nl_bytes)
    input_fail(path, "corrupt GSD file (name list cut short)");
  if (nl.back() != 0)
    input_fail(path, "corrupt GSD file (name list not NUL terminated)");
  std::uint64_t pos = 0;
  while (pos < nl_bytes && nl[pos] != 0) {
    const char* s = reinterpret_cast<const char*>(nl.data() + pos);
    const std::size_t len = strnlen(s, nl_bytes - pos);
    if (L.names.size() >= kNoId)
      input_fail(path, "corrupt GSD file (more than 65535 chunk names)");
    L.ids.emplace(std::string(s, len), static_cast<std::uint16_t>(L.names.size()));
    L.names.emplace_back(s, len);
    pos += v1 ? kNameBlockBytes : len + 1;
  }
  L.namelist_used = pos;

  const std::uint64_t ix_bytes = checked_mul(h.index_allocated, kEntryBytes, ok);
  const std::uint64_t ix_end = checked_add(h.index_location, ix_bytes, ok);
  if (!ok || ix_end > L.file_size)
    input_fail(path, "corrupt GSD file (index lies outside the file)");
  std::vector<unsigned char> ix(ix_bytes);
  if (pread_some(fd, ix.data(), ix_bytes, h.index_location, path, "index") !=
      ix_bytes)
    input_fail(path, "corrupt GSD file (index cut short)");
  for (std::uint64_t i = 0; i < h.index_allocated; ++i) {
    const Entry e = decode_entry(ix.data() + i * kEntryBytes);
    if (e.location == 0) break;  // the first empty slot ends the list
    // Each message names the entry, its frame and (when it has one) its chunk.
    const std::string chunk =
        e.id < L.names.size() ? "chunk " + L.names[e.id] : "chunk id " + std::to_string(e.id);
    auto bad = [&](const std::string& what) {
      input_fail(path, "corrupt GSD file (index entry " + std::to_string(i) + ", frame " +
                           std::to_string(e.frame) + ", " + chunk + ": " + what + ")");
    };
    if (e.id >= L.names.size())
      bad("names no chunk: the name list has " + std::to_string(L.names.size()) + " names");
    if (type_size(e.type) == 0) bad("unknown GSD type " + std::to_string(e.type));
    if (e.flags != 0) bad("unknown flags " + std::to_string(e.flags));
    if (e.frame >= h.index_allocated)
      bad("frame number beyond the index size " + std::to_string(h.index_allocated));
    bool fits = true;
    const std::uint64_t bytes =
        checked_mul(checked_mul(e.n, e.m, fits), type_size(e.type), fits);
    const std::uint64_t end = checked_add(e.location, bytes, fits);
    if (!fits)
      bad(std::to_string(e.n) + " x " + std::to_string(e.m) + " values do not fit in 64 bits");
    if (end > L.file_size)
      bad("its " + std::to_string(bytes) + " bytes at offset " + std::to_string(e.location) +
          " end beyond the end of the file (" + std::to_string(L.file_size) +
          " bytes): the file was cut short, e.g. a torn last frame of a killed writer "
          "or an incomplete copy");
    if (!L.entries.empty()) {
      const Entry& p = L.entries.back();
      const bool ordered = v1 ? e.frame >= p.frame
                              : (e.frame > p.frame || (e.frame == p.frame && e.id > p.id));
      if (!ordered) bad("out of order");
    }
    L.by_key.emplace(std::make_pair(e.frame, e.id), L.entries.size());
    L.entries.push_back(e);
  }
  L.frames = L.entries.empty() ? 0 : L.entries.back().frame + 1;
  return L;
}

std::vector<unsigned char> read_chunk(int fd, const Entry& e,
                                      const std::string& path,
                                      const std::string& name) {
  const std::uint64_t bytes = e.n * e.m * type_size(e.type);  // validated
  std::vector<unsigned char> data(bytes);
  if (pread_some(fd, data.data(), bytes, e.location, path, "chunk " + name) !=
      bytes)
    input_fail(path, "chunk " + name + " cut short");
  return data;
}

// ------------------------------------------------------------ coordinates

// Brings (x, y) into [0, lx) x [0, ly); crossing y = 0 or y = ly moves x by
// the Lees-Edwards offset xy * ly. Points already inside are left bit-exact.
void wrap_lees_edwards(double& x, double& y, double lx, double ly, double xy) {
  if (y < 0 || y >= ly) {
    const double m = std::floor(y / ly);
    y -= m * ly;
    x -= m * xy * ly;
    if (y < 0) { y += ly; x += xy * ly; }
    if (y >= ly) y = std::nextafter(ly, 0.0);  // rounding only
  }
  if (x < 0 || x >= lx) {
    x -= std::floor(x / lx) * lx;
    if (x < 0) x += lx;
    if (x >= lx) x = std::nextafter(lx, 0.0);
  }
}

// Maps a simulation position into HOOMD's centred tilted box, as float32
// values that satisfy the schema's box test when evaluated in double on the
// stored float box (float rounding can land exactly on an open boundary).
std::array<float, 2> to_hoomd(double x, double y, double lx, double ly,
                              double xy, float flx, float fly, float fxy) {
  const double yh = y - ly / 2;
  double xh = x - lx / 2;
  const double lo = -lx / 2 + xy * yh;
  xh -= std::floor((xh - lo) / lx) * lx;
  float fy = static_cast<float>(yh);
  for (int i = 0; i < 64 && fy >= double(fly) / 2; ++i)
    fy = std::nextafter(fy, -INFINITY);
  for (int i = 0; i < 64 && fy < -double(fly) / 2; ++i)
    fy = std::nextafter(fy, INFINITY);
  float fx = static_cast<float>(xh);
  const double flo = -double(flx) / 2 + double(fxy) * double(fy);
  const double fhi = double(flx) / 2 + double(fxy) * double(fy);
  for (int i = 0; i < 64 && fx >= fhi; ++i) fx = std::nextafter(fx, -INFINITY);
  for (int i = 0; i < 64 && fx < flo; ++i) fx = std::nextafter(fx, INFINITY);
  return {fx, fy};
}

// ----------------------------------------------------------------- shapes

// OVITO accepts only Polygon shapes with at least three 2D vertices
// (doc/shapes.rst: vertices are Nx2), so a spherocylinder is a thin rounded
// rectangle of half-height e with rounding radius R - e: the outline differs
// from the true one by less than e (about R/1000). e is a power of two a
// little below R, which makes R - e and (R - e) + e exact, so a reader gets R
// back bit for bit as rounding_radius + max|vertex y|.
std::string shape_json(double radius, double half_length) {
  nlohmann::json j;
  if (half_length == 0) {
    j["type"] = "Sphere";
    j["diameter"] = 2 * radius;
  } else {
    const double e = std::ldexp(1.0, std::ilogb(radius) - 10);
    const double a = half_length;
    j["type"] = "Polygon";
    j["rounding_radius"] = radius - e;
    j["vertices"] = nlohmann::json::array({nlohmann::json::array({-a, -e}),
                                           nlohmann::json::array({a, -e}),
                                           nlohmann::json::array({a, e}),
                                           nlohmann::json::array({-a, e})});
  }
  return j.dump();
}

// Inverse of shape_json; also takes the 2-vertex spine form [[-A,0],[A,0]]
// (2 or 3 coordinates) that other writers use for spherocylinders.
void parse_shape(const std::string& text, double& radius, double& half_length,
                 const std::string& path, std::size_t type_index) {
  const std::string where =
      "chunk " + kTypeShapes + " entry " + std::to_string(type_index);
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    input_fail(path, where + " is not a JSON object");
  try {
    const std::string type = j.at("type").get<std::string>();
    if (type == "Sphere") {
      radius = j.at("diameter").get<double>() / 2;
      half_length = 0;
    } else if (type == "Polygon") {
      const double rr = j.value("rounding_radius", 0.0);
      const auto& verts = j.at("vertices");
      if (!verts.is_array() || verts.size() < 2)
        input_fail(path, where + " needs at least two vertices");
      double a = 0, e = 0;
      for (const auto& v : verts) {
        if (!v.is_array() || v.size() < 2 || v.size() > 3)
          input_fail(path, where + " has a malformed vertex");
        a = std::max(a, std::fabs(v[0].get<double>()));
        e = std::max(e, std::fabs(v[1].get<double>()));
      }
      for (const auto& v : verts)
        if (std::fabs(v[0].get<double>()) != a ||
            std::fabs(v[1].get<double>()) != e)
          input_fail(path, where + " is a polygon but not a spherocylinder");
      radius = rr + e;
      half_length = a;
    } else {
      input_fail(path, where + " has unsupported shape type '" + type + "'");
    }
  } catch (const nlohmann::json::exception& ex) {
    input_fail(path, where + ": " + ex.what());
  }
  if (!(radius > 0) || !std::isfinite(radius) || !(half_length >= 0) ||
      !std::isfinite(half_length))
    input_fail(path, where + " has an invalid size");
}

// Rows of NUL-padded strings, the schema's encoding of types / type_shapes.
std::vector<unsigned char> string_rows(const std::vector<std::string>& s,
                                       std::uint32_t& width) {
  std::size_t w = 0;
  for (const auto& t : s) w = std::max(w, t.size());
  width = static_cast<std::uint32_t>(w + 1);
  std::vector<unsigned char> out(s.size() * width, 0);
  for (std::size_t i = 0; i < s.size(); ++i)
    std::memcpy(out.data() + i * width, s[i].data(), s[i].size());
  return out;
}

std::vector<std::string> split_rows(const std::vector<unsigned char>& data,
                                    const Entry& e) {
  std::vector<std::string> out;
  for (std::uint64_t r = 0; r < e.n; ++r)
    out.push_back(fixed_string(data.data() + r * e.m, e.m));
  return out;
}

// ---------------------------------------------------------------- writing

struct Pending {
  std::string name;
  std::uint8_t type;
  std::uint64_t n;
  std::uint32_t m;
  std::vector<unsigned char> bytes;
};

template <typename T>
Pending make_chunk(const std::string& name, std::uint8_t type, std::uint64_t n,
                   std::uint32_t m, const std::vector<T>& values) {
  Pending p{name, type, n, m, std::vector<unsigned char>(values.size() * sizeof(T))};
  if (!values.empty()) std::memcpy(p.bytes.data(), values.data(), p.bytes.size());
  return p;
}

bool valid_name(const std::string& s) {
  return !s.empty() && s.find('\0') == std::string::npos;
}

void validate(const GsdFrame& f, const std::string& path) {
  auto bad = [&](const std::string& what) {
    input_fail(path, "cannot write frame at step " + std::to_string(f.step) +
                         ": " + what);
  };
  if (!(f.lx > 0) || !(f.ly > 0) || !std::isfinite(f.lx) ||
      !std::isfinite(f.ly) || !std::isfinite(f.xy))
    bad("box lx, ly must be finite and positive, xy finite");
  const std::size_t n = f.x.size();
  if (f.y.size() != n || f.theta.size() != n || f.type_id.size() != n)
    bad("x, y, theta and type_id must have the same length");
  if (n > 0xFFFFFFFFULL) bad("too many particles for particles/N (uint32)");
  if (f.types.empty()) bad("at least one particle type is needed");
  if (f.type_radius.size() != f.types.size() ||
      f.type_half_length.size() != f.types.size())
    bad("type_radius and type_half_length need one value per type");
  for (std::size_t t = 0; t < f.types.size(); ++t) {
    if (!valid_name(f.types[t])) bad("type names must be non-empty, no NUL");
    if (!(f.type_radius[t] > 0) || !std::isfinite(f.type_radius[t]) ||
        !std::isnormal(f.type_radius[t]))
      bad("type_radius must be finite and positive");
    if (!(f.type_half_length[t] >= 0) || !std::isfinite(f.type_half_length[t]))
      bad("type_half_length must be finite and non-negative");
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(f.x[i]) || !std::isfinite(f.y[i]) ||
        !std::isfinite(f.theta[i]))
      bad("particle " + std::to_string(i) + " has a non-finite coordinate");
    if (f.type_id[i] >= f.types.size())
      bad("particle " + std::to_string(i) + " has type_id out of range");
  }
  for (const auto& [name, values] : f.extras) {
    if (!valid_name(name)) bad("extra names must be non-empty, no NUL");
    const bool fits = n == 0 ? values.empty()
                             : (!values.empty() && values.size() % n == 0 &&
                                values.size() / n <= 0xFFFFFFFFULL);
    if (!fits)
      bad("extra '" + name + "' must hold a positive multiple of N values");
  }
  for (const auto& scalar : f.log_scalars) {
    const std::string& name = scalar.first;
    if (!valid_name(name) || name.rfind("particles/", 0) == 0)
      bad("log scalar '" + name +
          "' must be non-empty, no NUL, outside particles/");
  }
}

// Raw chunk content used to decide whether frame k repeats frame 0.
struct ChunkBytes {
  std::uint8_t type;
  std::uint64_t n;
  std::uint32_t m;
  std::vector<unsigned char> bytes;
  bool operator==(const ChunkBytes&) const = default;
};

}  // namespace

struct GsdWriter::Impl {
  std::string path;
  Fd fd;
  Header header;
  std::uint64_t file_size = 0;
  std::string namelist;  // bytes in use: names, each NUL terminated
  std::unordered_map<std::string, std::uint16_t> ids;
  std::uint64_t names = 0;    // ids handed out, the next one is this
  std::uint64_t entries = 0;  // committed index entries
  std::uint64_t frames = 0;
  std::optional<ChunkBytes> frame0_types, frame0_shapes;
  bool broken = false;

  void create();
  void open_existing();
  void commit(std::vector<Pending>& chunks);
};

// The empty file is built under a temporary name and renamed into place, so
// a crash while creating leaves the old file or a complete empty one, never
// a header without its index and name list.
void GsdWriter::Impl::create() {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  fd.reset(::open(tmp.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (fd.get() < 0) io_fail(path, "cannot create " + tmp + ": " + errno_text());
  try {
    header = Header{};
    header.gsd_version = kFileVersion;
    header.schema_version = kSchemaVersion;
    header.application = "spheroshear";
    header.schema = "hoomd";
    header.index_location = kHeaderBytes;
    header.index_allocated = kInitialIndexEntries;
    header.namelist_location = kHeaderBytes + kInitialIndexEntries * kEntryBytes;
    header.namelist_blocks = kInitialNamelistBytes / kNameBlockBytes;
    std::vector<unsigned char> init(
        kHeaderBytes + kInitialIndexEntries * kEntryBytes + kInitialNamelistBytes, 0);
    const auto hb = encode(header);
    std::memcpy(init.data(), hb.data(), hb.size());
    pwrite_all(fd.get(), init.data(), init.size(), 0, path, "initial header");
    sync_fd(fd.get(), path);
    if (::rename(tmp.c_str(), path.c_str()) != 0)
      io_fail(path, "cannot create (rename from " + tmp + "): " + errno_text());
    file_size = init.size();
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  sync_parent_dir(path);
}

void GsdWriter::Impl::open_existing() {
  fd.reset(::open(path.c_str(), O_RDWR | O_CLOEXEC));
  if (fd.get() < 0) {
    if (errno == ENOENT) return create();
    io_fail(path, "cannot open for appending: " + errno_text());
  }
  if (file_size_of(fd.get(), path) == 0) return create();
  const Layout L = read_layout(fd.get(), path);
  if (L.header.gsd_version < make_version(2, 0))
    input_fail(path, "appending to GSD 1.x files is not supported");
  if (L.header.schema != "hoomd")
    input_fail(path, "schema is '" + L.header.schema + "', not 'hoomd'");
  header = L.header;
  // A writer killed inside a frame leaves its chunk data (and maybe a new
  // index copy) after the last committed byte, unreferenced. Cut the file
  // back to that byte, where an uninterrupted writer stands after the same
  // frames, so a resumed run appends to the same offsets and its trajectory
  // is byte-identical to one never interrupted. Committed: the current
  // index and name list blocks and every indexed chunk (read_layout checked
  // all of them against the file size).
  std::uint64_t committed =
      std::max(header.index_location + header.index_allocated * kEntryBytes,
               header.namelist_location + header.namelist_blocks * kNameBlockBytes);
  for (const Entry& e : L.entries) committed = std::max(committed, e.location + e.n * e.m * type_size(e.type));
  file_size = L.file_size;
  if (committed < file_size) {
    if (::ftruncate(fd.get(), static_cast<off_t>(committed)) != 0)
      io_fail(path, "cannot cut off the torn frame after the last committed one: " + errno_text());
    sync_fd(fd.get(), path);
    file_size = committed;
  }
  for (std::size_t i = 0; i < L.names.size(); ++i) {
    namelist += L.names[i];
    namelist.push_back('\0');
    ids.emplace(L.names[i], static_cast<std::uint16_t>(i));
  }
  names = L.names.size();
  entries = L.entries.size();
  frames = L.frames;
  // Readers stop at the first empty index slot, so bytes after it are
  // invisible now, but entries written in place below would make the slot
  // after them readable: a file from elsewhere (or a damaged one) with
  // garbage there would turn unreadable on append (found by fuzz_gsd).
  // Clear the unused tail once; readers see no change.
  const std::uint64_t tail = (header.index_allocated - entries) * kEntryBytes;
  if (tail > 0) {
    const std::uint64_t at = header.index_location + entries * kEntryBytes;
    std::vector<unsigned char> old_tail(tail);
    if (pread_some(fd.get(), old_tail.data(), tail, at, path, "index") != tail)
      io_fail(path, "index cut short");
    if (std::any_of(old_tail.begin(), old_tail.end(), [](unsigned char c) { return c != 0; })) {
      std::fill(old_tail.begin(), old_tail.end(), 0);
      pwrite_all(fd.get(), old_tail.data(), tail, at, path, "index tail");
      sync_fd(fd.get(), path);
    }
  }
  for (auto [name, slot] : {std::pair{&kTypes, &frame0_types},
                            std::pair{&kTypeShapes, &frame0_shapes}}) {
    if (const Entry* e = L.find(0, *name))
      *slot = ChunkBytes{e->type, e->n, e->m, read_chunk(fd.get(), *e, path, *name)};
  }
}

void GsdWriter::Impl::commit(std::vector<Pending>& chunks) {
  // Ids of names this frame introduces follow the ones already in the file.
  std::string new_names;
  std::vector<Entry> frame_entries;
  std::uint64_t next_id = names;
  std::unordered_map<std::string, std::uint16_t> added;
  std::uint64_t offset = file_size;
  std::vector<unsigned char> data;
  for (const Pending& c : chunks) {
    std::uint16_t id;
    if (auto it = ids.find(c.name); it != ids.end()) {
      id = it->second;
    } else {
      if (next_id >= kNoId) io_fail(path, "name list full (65535 names)");
      id = static_cast<std::uint16_t>(next_id++);
      added.emplace(c.name, id);
      new_names += c.name;
      new_names.push_back('\0');
    }
    frame_entries.push_back(Entry{frames, c.n, offset + data.size(), c.m, id,
                                  c.type, 0});
    data.insert(data.end(), c.bytes.begin(), c.bytes.end());
  }
  // gsd finds chunks by binary search over (frame, id).
  std::sort(frame_entries.begin(), frame_entries.end(),
            [](const Entry& a, const Entry& b) { return a.id < b.id; });

  // 1. Chunk data, synced before anything can point at it.
  pwrite_all(fd.get(), data.data(), data.size(), file_size, path, "chunk data");
  std::uint64_t end = file_size + data.size();
  sync_fd(fd.get(), path);

  // 2. Commit. A frame that brings new names or outgrows the index gets a
  // fresh copy of the name list and of the index (old entries plus this
  // frame's) at the end of the file, and one header write switches to both:
  // names written in place ahead of their entries would, after a crash, be
  // orphans, and gsd.hoomd 2.7 fails on log/ names absent from frame 0.
  // Other frames just write their entries after the last committed one.
  const std::uint64_t needed =
      std::max(entries + frame_entries.size(), frames + 1);
  std::vector<unsigned char> eb(frame_entries.size() * kEntryBytes);
  for (std::size_t i = 0; i < frame_entries.size(); ++i)
    encode(frame_entries[i], eb.data() + i * kEntryBytes);
  if (!new_names.empty() || needed > header.index_allocated) {
    Header next = header;
    if (!new_names.empty()) {
      const std::string all = namelist + new_names;
      std::uint64_t capacity = header.namelist_blocks * kNameBlockBytes;
      capacity = std::max(capacity, kNameBlockBytes);  // a file from elsewhere may declare none
      while (all.size() + 1 > capacity) capacity *= 2;  // keeps a final NUL
      std::vector<unsigned char> block(capacity, 0);
      std::memcpy(block.data(), all.data(), all.size());
      pwrite_all(fd.get(), block.data(), block.size(), end, path, "name list");
      next.namelist_location = end;
      next.namelist_blocks = capacity / kNameBlockBytes;
      end += capacity;
    }
    // A file from elsewhere may declare an empty index: doubling 0 never
    // grows (found by fuzz_gsd as a hang).
    std::uint64_t alloc = std::max<std::uint64_t>(header.index_allocated, 1);
    if (needed > alloc)
      while (alloc <= needed) alloc *= 2;  // gsd.c's growth rule
    std::vector<unsigned char> block(alloc * kEntryBytes, 0);
    if (pread_some(fd.get(), block.data(), entries * kEntryBytes,
                   header.index_location, path, "index") != entries * kEntryBytes)
      io_fail(path, "index cut short while copying it");
    std::memcpy(block.data() + entries * kEntryBytes, eb.data(), eb.size());
    pwrite_all(fd.get(), block.data(), block.size(), end, path, "index copy");
    next.index_location = end;
    next.index_allocated = alloc;
    end += block.size();
    sync_fd(fd.get(), path);
    const auto hb = encode(next);
    pwrite_all(fd.get(), hb.data(), hb.size(), 0, path, "header");
    header = next;
  } else {
    pwrite_all(fd.get(), eb.data(), eb.size(),
               header.index_location + entries * kEntryBytes, path,
               "index entries");
  }
  sync_fd(fd.get(), path);

  namelist += new_names;
  for (auto& [name, id] : added) ids.emplace(name, id);
  names = next_id;
  entries += frame_entries.size();
  file_size = end;
  ++frames;
}

GsdWriter::GsdWriter(const std::string& path, bool truncate)
    : impl_(new Impl) {
  impl_->path = path;
  try {
    if (truncate)
      impl_->create();
    else
      impl_->open_existing();
  } catch (...) {
    delete impl_;
    throw;
  }
}

GsdWriter::~GsdWriter() { delete impl_; }

std::uint64_t GsdWriter::frames() const { return impl_->frames; }

void GsdWriter::write_frame(const GsdFrame& f) {
  Impl& w = *impl_;
  if (w.broken)
    io_fail(w.path, "an earlier write failed; the writer must be reopened");
  validate(f, w.path);
  const std::size_t n = f.x.size();
  const float flx = static_cast<float>(f.lx), fly = static_cast<float>(f.ly),
              fxy = static_cast<float>(f.xy);

  std::vector<Pending> chunks;
  chunks.push_back(make_chunk(kStep, kUint64, 1, 1, std::vector<std::uint64_t>{f.step}));
  if (w.frames == 0)
    chunks.push_back(make_chunk(kDimensions, kUint8, 1, 1, std::vector<std::uint8_t>{2}));
  chunks.push_back(make_chunk(kBox, kFloat, 6, 1,
                              std::vector<float>{flx, fly, 1.0f, fxy, 0.0f, 0.0f}));
  chunks.push_back(make_chunk(kBoxF64, kDouble, 3, 1,
                              std::vector<double>{f.lx, f.ly, f.xy}));
  chunks.push_back(make_chunk(kN, kUint32, 1, 1,
                              std::vector<std::uint32_t>{static_cast<std::uint32_t>(n)}));

  std::vector<std::string> shapes;
  for (std::size_t t = 0; t < f.types.size(); ++t)
    shapes.push_back(shape_json(f.type_radius[t], f.type_half_length[t]));
  std::uint32_t width = 0;
  auto types_bytes = string_rows(f.types, width);
  ChunkBytes types{kInt8, f.types.size(), width, std::move(types_bytes)};
  auto shape_bytes = string_rows(shapes, width);
  ChunkBytes shape{kInt8, shapes.size(), width, std::move(shape_bytes)};
  // Readers take a chunk missing from frame k from frame 0.
  const bool first = w.frames == 0;
  if (first || !w.frame0_types || !(*w.frame0_types == types))
    chunks.push_back(Pending{kTypes, types.type, types.n, types.m, types.bytes});
  if (first || !w.frame0_shapes || !(*w.frame0_shapes == shape))
    chunks.push_back(Pending{kTypeShapes, shape.type, shape.n, shape.m, shape.bytes});

  if (n > 0) {
    std::vector<float> pos(3 * n), quat(4 * n), diameter(n);
    std::vector<double> pos64(2 * n), theta64(n);
    for (std::size_t i = 0; i < n; ++i) {
      double x = f.x[i], y = f.y[i];
      wrap_lees_edwards(x, y, f.lx, f.ly, f.xy);
      const auto h = to_hoomd(x, y, f.lx, f.ly, f.xy, flx, fly, fxy);
      pos[3 * i] = h[0];
      pos[3 * i + 1] = h[1];
      pos[3 * i + 2] = 0.0f;
      pos64[2 * i] = x;
      pos64[2 * i + 1] = y;
      quat[4 * i] = static_cast<float>(std::cos(f.theta[i] / 2));
      quat[4 * i + 1] = 0.0f;
      quat[4 * i + 2] = 0.0f;
      quat[4 * i + 3] = static_cast<float>(std::sin(f.theta[i] / 2));
      theta64[i] = f.theta[i];
      diameter[i] = static_cast<float>(2 * f.type_radius[f.type_id[i]]);
    }
    chunks.push_back(make_chunk(kPosition, kFloat, n, 3, pos));
    chunks.push_back(make_chunk(kOrientation, kFloat, n, 4, quat));
    chunks.push_back(make_chunk(kTypeid, kUint32, n, 1, f.type_id));
    chunks.push_back(make_chunk(kDiameter, kFloat, n, 1, diameter));
    chunks.push_back(make_chunk(kPositionF64, kDouble, n, 2, pos64));
    chunks.push_back(make_chunk(kThetaF64, kDouble, n, 1, theta64));
    for (const auto& [name, values] : f.extras)
      chunks.push_back(make_chunk(kLogParticlesPrefix + name, kDouble, n,
                                  static_cast<std::uint32_t>(values.size() / n),
                                  values));
  }
  for (const auto& [name, value] : f.log_scalars)
    chunks.push_back(make_chunk(kLogPrefix + name, kDouble, 1, 1, std::vector<double>{value}));

  std::set<std::string> seen;
  for (const Pending& c : chunks)
    if (!seen.insert(c.name).second)
      input_fail(w.path, "cannot write frame: chunk name " + c.name +
                             " used twice (an extra or log name collides)");

  try {
    w.commit(chunks);
  } catch (...) {
    // The in-memory view no longer matches the file.
    w.broken = true;
    throw;
  }
  if (first) {
    w.frame0_types = std::move(types);
    w.frame0_shapes = std::move(shape);
  }
}

// ---------------------------------------------------------------- reading

namespace {

struct Reader {
  std::string path;
  Fd fd;
  Layout L;

  explicit Reader(const std::string& p) : path(p) {
    fd.reset(::open(p.c_str(), O_RDONLY | O_CLOEXEC));
    if (fd.get() < 0) io_fail(p, "cannot open for reading: " + errno_text());
    L = read_layout(fd.get(), p);
  }

  // The chunk in `frame`, else in frame 0 (hoomd schema defaults).
  const Entry* find(std::uint64_t frame, const std::string& name) const {
    if (const Entry* e = L.find(frame, name)) return e;
    return L.find(0, name);
  }

  const Entry& require(std::uint64_t frame, const std::string& name) const {
    const Entry* e = find(frame, name);
    if (!e)
      input_fail(path, "frame " + std::to_string(frame) + " lacks chunk " + name);
    return *e;
  }

  // "frame F chunk NAME" for messages: the frame the entry belongs to,
  // which is frame 0 when frame `frame` takes the chunk from there.
  static std::string where(const Entry& e, const std::string& name) {
    return "frame " + std::to_string(e.frame) + " chunk " + name;
  }
  [[noreturn]] void fail(const Entry& e, const std::string& name,
                         const std::string& what) const {
    input_fail(path, where(e, name) + ": " + what);
  }

  // Type and shape against the schema; n = 0 or m = 0 take any count.
  void check(const Entry& e, const std::string& name,
             std::initializer_list<std::uint8_t> types, std::uint64_t n,
             std::uint32_t m) const {
    if (std::find(types.begin(), types.end(), e.type) == types.end()) {
      std::string want;
      for (std::uint8_t t : types) want += (want.empty() ? "" : " or ") + type_name(t);
      fail(e, name, "has GSD type " + type_name(e.type) + ", the schema says " + want);
    }
    if ((n != 0 && e.n != n) || (m != 0 && e.m != m))
      fail(e, name, "is " + std::to_string(e.n) + " x " + std::to_string(e.m) + ", expected " +
                        (n ? std::to_string(n) : "N") + " x " + (m ? std::to_string(m) : "M"));
  }

  // A per-particle chunk: rows must be particles/N of the frame.
  void check_rows(const Entry& e, const std::string& name,
                  std::initializer_list<std::uint8_t> types, std::uint64_t n,
                  std::uint32_t m, std::uint64_t frame) const {
    if (e.n != n)
      fail(e, name, "has " + std::to_string(e.n) + " rows but particles/N = " +
                        std::to_string(n) + " in frame " + std::to_string(frame));
    check(e, name, types, n, m);
  }

  template <typename T>
  std::vector<T> values(const Entry& e, const std::string& name) const {
    const auto raw = read_chunk(fd.get(), e, path, name);
    std::vector<T> out(raw.size() / sizeof(T));
    if (!out.empty()) std::memcpy(out.data(), raw.data(), out.size() * sizeof(T));
    return out;
  }

  std::vector<double> as_doubles(const Entry& e, const std::string& name) const {
    if (e.type == kDouble) return values<double>(e, name);
    const auto f = values<float>(e, name);
    return std::vector<double>(f.begin(), f.end());
  }
};

}  // namespace

std::uint64_t gsd_frame_count(const std::string& path) {
  return Reader(path).L.frames;
}

GsdFrame read_gsd_frame(const std::string& path, std::int64_t index) {
  const Reader r(path);
  const std::uint64_t frames = r.L.frames;
  if (frames == 0) input_fail(path, "has no frames");
  const std::int64_t signed_frames = static_cast<std::int64_t>(frames);
  const std::int64_t resolved = index < 0 ? signed_frames + index : index;
  if (resolved < 0 || resolved >= signed_frames)
    input_fail(path, "frame " + std::to_string(index) + " out of range (" +
                         std::to_string(frames) + " frames)");
  const std::uint64_t fr = static_cast<std::uint64_t>(resolved);
  const std::string frame_text = "frame " + std::to_string(fr);
  GsdFrame f;

  if (const Entry* e = r.find(fr, kStep)) {
    r.check(*e, kStep, {kUint64}, 1, 1);
    f.step = r.values<std::uint64_t>(*e, kStep)[0];
  }

  const Entry& box = r.require(fr, kBox);
  r.check(box, kBox, {kFloat}, 6, 1);
  const auto b = r.values<float>(box, kBox);
  f.lx = b[0];
  f.ly = b[1];
  f.xy = b[3];
  const Entry* box_used = &box;
  const std::string* box_name = &kBox;
  // The exact box only counts when it was written with this box chunk.
  if (const Entry* e = r.L.find(box.frame, kBoxF64)) {
    r.check(*e, kBoxF64, {kDouble}, 3, 1);
    const auto b64 = r.values<double>(*e, kBoxF64);
    f.lx = b64[0];
    f.ly = b64[1];
    f.xy = b64[2];
    box_used = e;
    box_name = &kBoxF64;
  }
  if (!(f.lx > 0) || !(f.ly > 0) || !std::isfinite(f.lx) || !std::isfinite(f.ly) ||
      !std::isfinite(f.xy))
    r.fail(*box_used, *box_name,
           "holds an invalid box (Lx = " + std::to_string(f.lx) + ", Ly = " +
               std::to_string(f.ly) + ", xy = " + std::to_string(f.xy) +
               "; Lx, Ly must be finite and positive, xy finite)");

  const Entry& ne = r.require(fr, kN);
  r.check(ne, kN, {kUint32}, 1, 1);
  const std::uint64_t n = r.values<std::uint32_t>(ne, kN)[0];

  const Entry& te = r.require(fr, kTypes);
  r.check(te, kTypes, {kInt8, kUint8}, 0, 0);
  // Zero rows or zero-width rows would make every typeid invalid and let
  // the row count run free of the file size (n x 0 bytes fit anywhere).
  if (te.n == 0 || te.m == 0)
    r.fail(te, kTypes, "is " + std::to_string(te.n) + " x " + std::to_string(te.m) +
                           ": at least one type name is needed");
  f.types = split_rows(read_chunk(r.fd.get(), te, path, kTypes), te);
  const Entry& se = r.require(fr, kTypeShapes);
  r.check(se, kTypeShapes, {kInt8, kUint8}, f.types.size(), 0);
  if (se.m == 0) r.fail(se, kTypeShapes, "has rows of width 0: one shape per type is needed");
  const auto shapes = split_rows(read_chunk(r.fd.get(), se, path, kTypeShapes), se);
  f.type_radius.resize(f.types.size());
  f.type_half_length.resize(f.types.size());
  for (std::size_t t = 0; t < shapes.size(); ++t)
    parse_shape(shapes[t], f.type_radius[t], f.type_half_length[t], path, t);

  // A per-particle chunk from frame 0 only stands in when N is unchanged.
  auto per_particle = [&](const std::string& name) -> const Entry* {
    if (const Entry* e = r.L.find(fr, name)) return e;
    const Entry* e0 = r.L.find(0, name);
    return (e0 && e0->n == n) ? e0 : nullptr;
  };
  auto finite_or_fail = [&](const Entry& e, const std::string& name, std::uint64_t i,
                            double v, const char* what) {
    if (!std::isfinite(v))
      r.fail(e, name, "particle " + std::to_string(i) + " has a non-finite " + what + " (" +
                          std::to_string(v) + ")");
  };

  if (n > 0) {
    // Sizes are checked against the chunks, which lie inside the file,
    // before anything of size N is allocated.
    const Entry* pe = per_particle(kPosition);
    if (!pe)
      input_fail(path, frame_text + " lacks chunk " + kPosition + " (particles/N = " +
                           std::to_string(n) + ")");
    r.check_rows(*pe, kPosition, {kFloat}, n, 3, fr);
    f.x.resize(n);
    f.y.resize(n);
    f.theta.assign(n, 0.0);
    f.type_id.assign(n, 0);
    // Exact positions count only when written alongside this position chunk.
    const Entry* p64 = r.L.find(pe->frame, kPositionF64);
    const Entry& pused = p64 ? *p64 : *pe;
    const std::string& pname = p64 ? kPositionF64 : kPosition;
    if (p64) {
      r.check_rows(*p64, kPositionF64, {kDouble}, n, 2, fr);
      const auto v = r.values<double>(*p64, kPositionF64);
      for (std::uint64_t i = 0; i < n; ++i) {
        f.x[i] = v[2 * i];
        f.y[i] = v[2 * i + 1];
      }
    } else {
      const auto v = r.values<float>(*pe, kPosition);
      for (std::uint64_t i = 0; i < n; ++i) {
        finite_or_fail(*pe, kPosition, i, v[3 * i], "x");
        finite_or_fail(*pe, kPosition, i, v[3 * i + 1], "y");
        f.x[i] = double(v[3 * i]) + f.lx / 2;
        f.y[i] = double(v[3 * i + 1]) + f.ly / 2;
      }
    }
    for (std::uint64_t i = 0; i < n; ++i) {
      finite_or_fail(pused, pname, i, f.x[i], "x");
      finite_or_fail(pused, pname, i, f.y[i], "y");
      // Points inside the box stay bit-exact; others wrap as the engine would.
      wrap_lees_edwards(f.x[i], f.y[i], f.lx, f.ly, f.xy);
      if (!std::isfinite(f.x[i]) || !std::isfinite(f.y[i]))
        r.fail(pused, pname, "particle " + std::to_string(i) +
                                 " lies too far outside the box to be wrapped into it");
    }

    const Entry* oe = per_particle(kOrientation);
    const Entry* t64 = r.L.find(oe ? oe->frame : fr, kThetaF64);
    if (t64 && t64->n == n) {
      r.check_rows(*t64, kThetaF64, {kDouble}, n, 1, fr);
      f.theta = r.values<double>(*t64, kThetaF64);
      for (std::uint64_t i = 0; i < n; ++i)
        finite_or_fail(*t64, kThetaF64, i, f.theta[i], "angle");
    } else if (oe) {
      r.check_rows(*oe, kOrientation, {kFloat}, n, 4, fr);
      const auto q = r.values<float>(*oe, kOrientation);
      for (std::uint64_t i = 0; i < n; ++i) {
        f.theta[i] = 2 * std::atan2(double(q[4 * i + 3]), double(q[4 * i]));
        finite_or_fail(*oe, kOrientation, i, f.theta[i], "orientation");
      }
    }

    if (const Entry* ie = per_particle(kTypeid)) {
      r.check_rows(*ie, kTypeid, {kUint32}, n, 1, fr);
      f.type_id = r.values<std::uint32_t>(*ie, kTypeid);
      for (std::uint64_t i = 0; i < n; ++i)
        if (f.type_id[i] >= f.types.size())
          r.fail(*ie, kTypeid, "particle " + std::to_string(i) + " has type " +
                                   std::to_string(f.type_id[i]) + " but " + kTypes +
                                   " names " + std::to_string(f.types.size()));
    }

    for (const std::string& name : r.L.names) {
      if (name.rfind(kLogParticlesPrefix, 0) != 0 || is_reserved_log(name)) continue;
      const Entry* e = per_particle(name);
      if (!e || (e->type != kDouble && e->type != kFloat) || e->m == 0) continue;
      if (e->n != n)
        r.fail(*e, name, "has " + std::to_string(e->n) + " rows but particles/N = " +
                             std::to_string(n) + " in frame " + std::to_string(fr));
      const std::string extra = name.substr(kLogParticlesPrefix.size());
      if (extra.empty() ||
          std::any_of(f.extras.begin(), f.extras.end(),
                      [&](const auto& x) { return x.first == extra; }))
        continue;  // a name this API cannot carry (empty, or listed twice)
      f.extras.emplace_back(extra, r.as_doubles(*e, name));
    }
  }

  for (const std::string& name : r.L.names) {
    if (name.rfind(kLogPrefix, 0) != 0 || name.rfind(kLogParticlesPrefix, 0) == 0 ||
        is_reserved_log(name))
      continue;
    const Entry* e = r.find(fr, name);
    if (!e || e->n * e->m != 1 || (e->type != kDouble && e->type != kFloat))
      continue;  // not a scalar this API can carry
    const std::string scalar = name.substr(kLogPrefix.size());
    if (scalar.empty() ||
        std::any_of(f.log_scalars.begin(), f.log_scalars.end(),
                    [&](const auto& x) { return x.first == scalar; }))
      continue;
    f.log_scalars.emplace_back(scalar, r.as_doubles(*e, name)[0]);
  }
  return f;
}

}  // namespace spheroshear
