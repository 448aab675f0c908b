// GSD trajectory files: the hoomd schema over the file layer of
// host/io/gsd_file.hpp (see host/io/gsd.hpp), written from the GSD
// specification (glotzerlab/gsd doc/schema-hoomd.rst, doc/shapes.rst) so that
// gsd.hoomd, freud and OVITO read what it writes, and it reads files those
// tools write.
//
// gsd.hoomd 2.7 (Debian) cannot read a frame k >= 1 when some log/ chunk
// name exists in the file but neither in frame k nor in frame 0: keep the set
// of extras and log scalars the same from frame 0 on.
#include "host/io/gsd.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>

#include "host/base/errors.hpp"
#include "host/io/gsd_file.hpp"
#include "kernels/box.hpp"

namespace spheroshear {
namespace {

using namespace gsd_file;

// gsd.hoomd 2.x accepts hoomd schema versions in [1.0, 2.0) and writes 1.4.
constexpr std::uint32_t kSchemaVersion = make_version(1, 4);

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

// ------------------------------------------------------------ coordinates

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

template <typename T>
Chunk make_chunk(const std::string& name, std::uint8_t type, std::uint64_t n,
                 std::uint32_t m, const std::vector<T>& values) {
  Chunk c{name, ChunkBytes{type, n, m, std::vector<unsigned char>(values.size() * sizeof(T))}};
  if (!values.empty()) std::memcpy(c.data.bytes.data(), values.data(), c.data.bytes.size());
  return c;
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

// The per-particle chunks of a frame with n > 0 particles.
void add_particle_chunks(const GsdFrame& f, float flx, float fly, float fxy,
                         std::vector<Chunk>& chunks) {
  const std::size_t n = f.x.size();
  std::vector<float> pos(3 * n), quat(4 * n), diameter(n);
  std::vector<double> pos64(2 * n), theta64(n);
  const LeesEdwardsBox box = LeesEdwardsBox::make(f.lx, f.ly, f.xy);
  for (std::size_t i = 0; i < n; ++i) {
    double x = f.x[i], y = f.y[i];
    box.wrap(x, y);  // inside points keep their bits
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

}  // namespace

struct GsdWriter::Impl {
  FileWriter file;
  // Frame 0's types and shapes: a later frame writes them only when they differ.
  std::optional<ChunkBytes> frame0_types, frame0_shapes;

  Impl(const std::string& path, bool truncate)
      : file(path, truncate, "hoomd", kSchemaVersion),
        frame0_types(file.opened_frame0(kTypes)),
        frame0_shapes(file.opened_frame0(kTypeShapes)) {}
};

GsdWriter::GsdWriter(const std::string& path, bool truncate)
    : impl_(new Impl(path, truncate)) {}

GsdWriter::~GsdWriter() { delete impl_; }

std::uint64_t GsdWriter::frames() const { return impl_->file.frames(); }

void GsdWriter::write_frame(const GsdFrame& f) {
  Impl& w = *impl_;
  w.file.require_usable();
  validate(f, w.file.path());
  const std::size_t n = f.x.size();
  const float flx = static_cast<float>(f.lx), fly = static_cast<float>(f.ly),
              fxy = static_cast<float>(f.xy);
  const bool first = w.file.frames() == 0;

  std::vector<Chunk> chunks;
  chunks.push_back(make_chunk(kStep, kUint64, 1, 1, std::vector<std::uint64_t>{f.step}));
  if (first)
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
  if (first || !w.frame0_types || !(*w.frame0_types == types))
    chunks.push_back(Chunk{kTypes, types});
  if (first || !w.frame0_shapes || !(*w.frame0_shapes == shape))
    chunks.push_back(Chunk{kTypeShapes, shape});

  if (n > 0) add_particle_chunks(f, flx, fly, fxy, chunks);
  for (const auto& [name, value] : f.log_scalars)
    chunks.push_back(make_chunk(kLogPrefix + name, kDouble, 1, 1, std::vector<double>{value}));

  std::set<std::string> seen;
  for (const Chunk& c : chunks)
    if (!seen.insert(c.name).second)
      input_fail(w.file.path(), "cannot write frame: chunk name " + c.name +
                                    " used twice (an extra or log name collides)");

  w.file.commit(chunks);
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

  // A per-particle chunk of `frame`; one from frame 0 only stands in when
  // N is unchanged.
  const Entry* per_particle(std::uint64_t frame, std::uint64_t n, const std::string& name) const {
    if (const Entry* e = L.find(frame, name)) return e;
    const Entry* e0 = L.find(0, name);
    return (e0 && e0->n == n) ? e0 : nullptr;
  }

  void finite_or_fail(const Entry& e, const std::string& name, std::uint64_t i, double v,
                      const char* what) const {
    if (!std::isfinite(v))
      fail(e, name, "particle " + std::to_string(i) + " has a non-finite " + what + " (" +
                        std::to_string(v) + ")");
  }
};

// configuration/box, or the exact float64 box written alongside it.
void read_box(const Reader& r, std::uint64_t fr, GsdFrame& f) {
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
}

// particles/types and the sizes from particles/type_shapes.
void read_types(const Reader& r, std::uint64_t fr, GsdFrame& f) {
  const Entry& te = r.require(fr, kTypes);
  r.check(te, kTypes, {kInt8, kUint8}, 0, 0);
  // Zero rows or zero-width rows would make every typeid invalid and let
  // the row count run free of the file size (n x 0 bytes fit anywhere).
  if (te.n == 0 || te.m == 0)
    r.fail(te, kTypes, "is " + std::to_string(te.n) + " x " + std::to_string(te.m) +
                           ": at least one type name is needed");
  f.types = split_rows(read_chunk(r.fd.get(), te, r.path, kTypes), te);
  const Entry& se = r.require(fr, kTypeShapes);
  r.check(se, kTypeShapes, {kInt8, kUint8}, f.types.size(), 0);
  if (se.m == 0) r.fail(se, kTypeShapes, "has rows of width 0: one shape per type is needed");
  const auto shapes = split_rows(read_chunk(r.fd.get(), se, r.path, kTypeShapes), se);
  f.type_radius.resize(f.types.size());
  f.type_half_length.resize(f.types.size());
  for (std::size_t t = 0; t < shapes.size(); ++t)
    parse_shape(shapes[t], f.type_radius[t], f.type_half_length[t], r.path, t);
}

// Positions (exact ones where written) wrapped into the box; sizes x, y,
// theta and type_id to n.
void read_positions(const Reader& r, std::uint64_t fr, std::uint64_t n, GsdFrame& f) {
  // Sizes are checked against the chunks, which lie inside the file,
  // before anything of size N is allocated.
  const Entry* pe = r.per_particle(fr, n, kPosition);
  if (!pe)
    input_fail(r.path, "frame " + std::to_string(fr) + " lacks chunk " + kPosition +
                           " (particles/N = " + std::to_string(n) + ")");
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
      r.finite_or_fail(*pe, kPosition, i, v[3 * i], "x");
      r.finite_or_fail(*pe, kPosition, i, v[3 * i + 1], "y");
      f.x[i] = double(v[3 * i]) + f.lx / 2;
      f.y[i] = double(v[3 * i + 1]) + f.ly / 2;
    }
  }
  const LeesEdwardsBox box = LeesEdwardsBox::make(f.lx, f.ly, f.xy);
  for (std::uint64_t i = 0; i < n; ++i) {
    r.finite_or_fail(pused, pname, i, f.x[i], "x");
    r.finite_or_fail(pused, pname, i, f.y[i], "y");
    // Points inside the box stay bit-exact; others wrap as the engine would.
    box.wrap(f.x[i], f.y[i]);
    if (!std::isfinite(f.x[i]) || !std::isfinite(f.y[i]))
      r.fail(pused, pname, "particle " + std::to_string(i) +
                               " lies too far outside the box to be wrapped into it");
  }
}

// Angles (exact ones where written), type ids and the float extras of
// log/particles/.
void read_particle_data(const Reader& r, std::uint64_t fr, std::uint64_t n, GsdFrame& f) {
  const Entry* oe = r.per_particle(fr, n, kOrientation);
  const Entry* t64 = r.L.find(oe ? oe->frame : fr, kThetaF64);
  if (t64 && t64->n == n) {
    r.check_rows(*t64, kThetaF64, {kDouble}, n, 1, fr);
    f.theta = r.values<double>(*t64, kThetaF64);
    for (std::uint64_t i = 0; i < n; ++i)
      r.finite_or_fail(*t64, kThetaF64, i, f.theta[i], "angle");
  } else if (oe) {
    r.check_rows(*oe, kOrientation, {kFloat}, n, 4, fr);
    const auto q = r.values<float>(*oe, kOrientation);
    for (std::uint64_t i = 0; i < n; ++i) {
      f.theta[i] = 2 * std::atan2(double(q[4 * i + 3]), double(q[4 * i]));
      r.finite_or_fail(*oe, kOrientation, i, f.theta[i], "orientation");
    }
  }

  if (const Entry* ie = r.per_particle(fr, n, kTypeid)) {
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
    const Entry* e = r.per_particle(fr, n, name);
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

// The float scalars of log/ outside log/particles/.
void read_log_scalars(const Reader& r, std::uint64_t fr, GsdFrame& f) {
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
}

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
  GsdFrame f;

  if (const Entry* e = r.find(fr, kStep)) {
    r.check(*e, kStep, {kUint64}, 1, 1);
    f.step = r.values<std::uint64_t>(*e, kStep)[0];
  }
  read_box(r, fr, f);

  const Entry& ne = r.require(fr, kN);
  r.check(ne, kN, {kUint32}, 1, 1);
  const std::uint64_t n = r.values<std::uint32_t>(ne, kN)[0];

  read_types(r, fr, f);
  if (n > 0) {
    read_positions(r, fr, n, f);
    read_particle_data(r, fr, n, f);
  }
  read_log_scalars(r, fr, f);
  return f;
}

}  // namespace spheroshear
