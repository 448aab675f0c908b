// Saving and restoring an Analyzer's accumulated state.
//
// Layout, in host/io/sections.hpp's ByteWriter encoding (little-endian,
// doubles and floats as their bit patterns, so a restored Analyzer holds
// exactly the sums it had; vectors and strings with a u64 length): magic
// "SSANALYS", u32 format version, the options and system echo, then the
// accumulated state, then an FNV-1a 64 checksum of everything before it.
// The blob travels inside a checkpoint, whose own checksum covers it too.
#include <cmath>
#include <cstring>
#include <sstream>

#include "host/analysis/analyzer_impl.hpp"
#include "host/base/errors.hpp"
#include "host/io/sections.hpp"

namespace spheroshear {

using namespace analysis_detail;

namespace {

constexpr char kStateMagic[8] = {'S', 'S', 'A', 'N', 'A', 'L', 'Y', 'S'};
constexpr std::uint32_t kStateVersion = 2;
constexpr std::size_t kChecksumSize = 8;

std::uint64_t fnv1a(const char* p, std::size_t len) {
  std::uint64_t h = 14695981039346656037ull;
  for (std::size_t i = 0; i < len; ++i) {
    h ^= static_cast<unsigned char>(p[i]);
    h *= 1099511628211ull;
  }
  return h;
}

ByteReader state_reader(const std::string& blob, std::size_t begin, std::size_t end) {
  return ByteReader(blob.data(), begin, end, [](const std::string& what, std::size_t pos) {
    throw InputError("analysis state: corrupt or truncated (" + what + " at byte " + std::to_string(pos) + ")");
  });
}

// The options and system echo in file order, for the writer (Put) and the
// reader (Get) alike. The blob must match them byte for byte.
template <class IO, class O, class S>
void each_echo_field(IO& io, O& o, S& s) {
  io.names("observables", "observable name", o.what);
  io.f64("from_strain", o.from_strain);
  io.f64("bin_width", o.bin_width);
  io.f64("window", o.window);
  io.f64("r_max", o.r_max);
  io.f64("strip_width", o.strip_width);
  io.f64("strain_window", o.strain_window);
  io.i64("grid", o.grid);
  io.i64("theta_bins", o.theta_bins);
  io.i64("director_bins", o.director_bins);
  io.optional_f64("director", o.director);  // a flag, then the value (0 when unset)
  io.flag("brute_force_pairs", o.brute_force_pairs);
  io.f64("shear_rate", s.shear_rate);
  io.flag("rods", s.rods);
}

struct Put {
  ByteWriter& w;
  void names(const char*, const char*, const std::vector<std::string>& v) {
    w.u64(v.size());
    for (const std::string& x : v) w.str(x);
  }
  void f64(const char*, double v) { w.f64(v); }
  void i64(const char*, int v) { w.i64(v); }
  void flag(const char*, bool v) { w.u64(v ? 1 : 0); }
  void optional_f64(const char*, const std::optional<double>& v) {
    w.u64(v ? 1 : 0);
    w.f64(v ? *v : 0.0);
  }
};

struct Get {
  ByteReader& r;
  void names(const char* what, const char* each, std::vector<std::string>& v) {
    // Each name takes at least its u64 length.
    const std::uint64_t count = r.count(what, 8);
    for (std::uint64_t k = 0; k < count; ++k) v.push_back(r.str(each));
  }
  void f64(const char* what, double& v) { v = r.f64(what); }
  void i64(const char* what, int& v) { v = static_cast<int>(r.i64(what)); }
  void flag(const char* what, bool& v) { v = r.u64(what) != 0; }
  void optional_f64(const char* what, std::optional<double>& v) {
    const bool has = r.u64(what) != 0;
    const double value = r.f64(what);
    if (has) v = value;
  }
};

void write_echo(ByteWriter& w, const AnalysisOptions& o, const AnalysisSystem& s) {
  Put put{w};
  each_echo_field(put, o, s);
}

std::string describe_options(const AnalysisOptions& o, const AnalysisSystem& s) {
  std::string what;
  for (const std::string& x : o.what) what += (what.empty() ? "" : ",") + x;
  std::ostringstream d;
  d.precision(17);
  d << "what=[" << (what.empty() ? "all" : what) << "] from_strain=" << o.from_strain
    << " bin_width=" << o.bin_width << " window=" << o.window << " r_max=" << o.r_max
    << " strip_width=" << o.strip_width << " strain_window=" << o.strain_window << " grid=" << o.grid
    << " theta_bins=" << o.theta_bins << " director_bins=" << o.director_bins << " director="
    << (o.director ? std::to_string(*o.director) : std::string("ensemble"))
    << " brute_force_pairs=" << o.brute_force_pairs << " shear_rate=" << s.shear_rate << " rods=" << s.rods;
  return d.str();
}

// The echo in the blob against this Analyzer's options and system.
void check_echo(const std::string& blob, ByteReader& r, const AnalysisOptions& opt, const AnalysisSystem& sys) {
  const std::size_t echo_begin = r.pos();
  AnalysisOptions o_saved;
  AnalysisSystem s_saved;
  Get get{r};
  each_echo_field(get, o_saved, s_saved);
  ByteWriter mine;
  write_echo(mine, opt, sys);
  if (blob.compare(echo_begin, r.pos() - echo_begin, mine.bytes()) != 0)
    throw InputError("analysis state was saved with other options or system: saved " +
                     describe_options(o_saved, s_saved) + "; now " + describe_options(opt, sys));
}

}  // namespace

std::string Analyzer::Impl::save() const {
  ByteWriter w;
  w.raw(kStateMagic, sizeof kStateMagic);
  w.u32(kStateVersion);
  write_echo(w, opt, sys);
  w.u64(ready ? 1 : 0);
  if (ready) {
    w.u64(n);
    w.f64(lx);
    w.f64(ly);
  }
  w.i64(frames_total);
  w.i64(frames_ensemble);
  w.i64(block_len);
  w.u64(blocks.size());
  for (const Block& b : blocks)
    for (int fd = 0; fd < kFields; ++fd) w.vec(b.v[fd]);
  w.vec(map);
  w.u64(rows.size());
  for (const FrameRow& r : rows) {
    w.i64(r.index);
    w.u64(r.step);
    w.f64(r.strain);
    w.f64(r.s2);
    w.f64(r.theta2);
  }
  w.u64(field.size());
  for (const FieldCell& c : field) {
    w.f32(c.s2);
    w.f32(c.theta2);
    w.u16(c.count);
  }
  w.u64(windows.size());
  for (const auto& [k, win] : windows) {
    w.i64(k);
    w.i64(win.frames);
    w.vec(win.sum);
    w.vec(win.cnt);
  }
  w.u64(fnv1a(w.bytes().data(), w.size()));
  return std::move(w.buffer());
}

void Analyzer::Impl::restore(const std::string& blob) {
  if (blob.size() < sizeof kStateMagic + sizeof kStateVersion + kChecksumSize ||
      std::memcmp(blob.data(), kStateMagic, sizeof kStateMagic) != 0)
    throw InputError("analysis state: not a spheroshear analysis state (bad magic or too short)");
  const std::size_t end = blob.size() - kChecksumSize;
  const std::uint64_t sum_stored = state_reader(blob, end, blob.size()).u64("checksum");
  if (fnv1a(blob.data(), end) != sum_stored) throw InputError("analysis state: checksum mismatch (corrupt data)");
  ByteReader r = state_reader(blob, sizeof kStateMagic, end);
  const std::uint32_t version = r.u32("version");
  if (version != kStateVersion)
    throw InputError("analysis state: format version " + std::to_string(version) + ", this build reads " +
                     std::to_string(kStateVersion));
  check_echo(blob, r, opt, sys);
  // Rebuild into a copy, so that a throw leaves *this unchanged.
  Impl t(opt, sys);
  if (r.u64("ready") != 0) {
    const std::uint64_t nn = r.u64("particles");
    const double lx_ = r.f64("Lx"), ly_ = r.f64("Ly");
    if (nn == 0 || nn > (1ull << 40) || !(lx_ > 0) || !(ly_ > 0) || !std::isfinite(lx_) || !std::isfinite(ly_))
      r.fail("box");
    t.setup(static_cast<std::size_t>(nn), lx_, ly_);
  }
  t.frames_total = r.i64("frames");
  t.frames_ensemble = r.i64("ensemble frames");
  t.block_len = r.i64("block length");
  if (t.frames_total < 0 || t.frames_ensemble < 0 || t.frames_ensemble > t.frames_total || t.block_len < 1)
    r.fail("counters");
  const std::uint64_t nb = r.u64("blocks");
  if (nb > kMaxBlocks || (nb > 0 && !t.ready)) r.fail("blocks");
  const Block shape = t.ready ? t.new_block() : Block{};
  for (std::uint64_t k = 0; k < nb; ++k) {
    Block b;
    for (int fd = 0; fd < kFields; ++fd) b.v[fd] = r.vec("block sums", shape.v[fd].size());
    t.blocks.push_back(std::move(b));
  }
  t.map = r.vec("density map", t.map.size());
  const std::uint64_t nr = r.count("frame rows", 40);
  if (static_cast<std::int64_t>(nr) != t.frames_total) r.fail("frame rows");
  for (std::uint64_t k = 0; k < nr; ++k) {
    FrameRow row;
    row.index = r.i64("frame row");
    row.step = r.u64("frame row");
    row.strain = r.f64("frame row");
    row.s2 = r.f64("frame row");
    row.theta2 = r.f64("frame row");
    t.rows.push_back(row);
  }
  const std::uint64_t nf = r.count("field cells", 10);
  const std::uint64_t cells = static_cast<std::uint64_t>(opt.grid) * opt.grid;
  if (nf != (t.want_field ? nr * cells : 0)) r.fail("field cells");
  t.field.resize(nf);
  for (FieldCell& c : t.field) {
    c.s2 = r.f32("field cell");
    c.theta2 = r.f32("field cell");
    c.count = r.u16("field cell");
  }
  const std::uint64_t nwin = r.count("flow windows", 40);
  for (std::uint64_t k = 0; k < nwin; ++k) {
    const std::int64_t key = r.i64("flow window");
    FlowWindow win;
    win.frames = r.i64("flow window");
    win.sum = r.vec("flow window", static_cast<std::size_t>(t.strips));
    win.cnt = r.vec("flow window", static_cast<std::size_t>(t.strips));
    t.windows[key] = std::move(win);
  }
  if (r.pos() != r.end()) r.fail("trailing bytes");
  *this = std::move(t);
}

}  // namespace spheroshear
