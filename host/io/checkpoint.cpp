// Checkpoint file format, atomic writer and validating reader.
//
// Layout (all integers little-endian, independent of the host's byte order):
//   magic      8 bytes  "SPHSHCK1"
//   version    u32      kFormatVersion
//   sections   repeated until the trailer, as host/io/sections.hpp writes
//              them: u32 name length (1..255), name bytes (ASCII),
//              u32 type code (1 bytes, 2 int32, 3 int64, 4 float64),
//              u64 element count, count * element-size payload bytes
//   crc        u32      zlib CRC-32 of every byte before it
// Doubles are their IEEE-754 bit patterns, so -0.0, denormals and NaN
// payloads survive and a resumed run is bitwise identical. Sections are found
// by name, so their order does not matter, a reader skips names it does not
// know (a newer writer may add fields without a version bump) and a field can
// never be silently read as its neighbour. n_particles is stored explicitly
// so that every per-particle array is checked against one count rather than
// against each other.
//
// The version is checked before the checksum: a future format may change the
// trailer, and "unsupported version" is the useful message then. Any change
// to the meaning of an existing section needs a new version; adding a
// section of an existing type does not. A new type code does need one: the
// payload length of an unknown type cannot be known, so an old reader could
// not skip such a section.
#include "host/io/checkpoint.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "host/base/errors.hpp"
#include "host/io/sections.hpp"

namespace spheroshear {
namespace {

constexpr char kMagic[8] = {'S', 'P', 'H', 'S', 'H', 'C', 'K', '1'};
constexpr std::uint32_t kFormatVersion = 1;
constexpr std::size_t kHeaderSize = sizeof(kMagic) + 4;
constexpr std::size_t kTrailerSize = 4;

// zlib's crc32 takes a uInt length; chunking keeps files over 4 GiB correct
// without relying on crc32_z (zlib >= 1.2.9, not on every cluster).
std::uint32_t crc_of(const unsigned char* p, std::size_t n) {
  uLong crc = crc32(0L, Z_NULL, 0);
  constexpr std::size_t kChunk = std::size_t{1} << 30;
  while (n > 0) {
    const std::size_t c = n < kChunk ? n : kChunk;
    crc = crc32(crc, p, static_cast<uInt>(c));
    p += c;
    n -= c;
  }
  return static_cast<std::uint32_t>(crc);
}

// The sections of a checkpoint in file order, for the writer (Put) and the
// reader (Get) alike, so that no field is named twice.
template <class IO, class Cp>
void each_section(IO& io, Cp& cp) {
  io.bytes("scene_toml", cp.scene_toml);
  io.i64("step", cp.step);
  io.f64("time", cp.time);
  io.f64("strain_total", cp.strain_total);
  io.f64("strain_offset", cp.strain_offset);
  io.f64("lx", cp.lx);
  io.f64("ly", cp.ly);
  const std::uint64_t n = io.count("n_particles", cp.x.size());
  Checkpoint::each_particle_array([&](const char* name, auto& v) { io.array(name, v, n); }, cp);
  io.i64("crossing_events", cp.crossing_events);
  io.i64("neighbor_rebuilds", cp.neighbor_rebuilds);
  io.i64("samples_written", cp.samples_written);
  io.i64("frames_written", cp.frames_written);
  io.flag("ref_valid", cp.ref_valid);
  io.flag("ref_pending", cp.ref_pending);
  io.i64("ref_step", cp.ref_step);
  // The list reference is all or nothing: n entries when valid, none otherwise.
  const std::uint64_t nref = cp.ref_valid ? n : 0;
  io.array("ref_x", cp.ref_x, nref);
  io.array("ref_y", cp.ref_y, nref);
  io.array("ref_ux", cp.ref_ux, nref);
  io.array("ref_uy", cp.ref_uy, nref);
  io.bytes("analysis_state", cp.analysis_state);
  // Present only in checkpoints of adaptive runs, so that fixed-step ones
  // are as they were before the adaptive integrator.
  if (io.optional("adaptive_dt", cp.has_adaptive)) {
    io.i64("adaptive_tick", cp.adaptive_tick);
    io.f64("adaptive_dt", cp.adaptive_dt);
    io.i64("adaptive_rejected", cp.adaptive_rejected);
    io.i64("adaptive_dt_min_accepts", cp.adaptive_dt_min_accepts);
    io.f64("ref_time", cp.ref_time);
  }
}

struct Put {
  SectionWriter w;
  void bytes(const char* name, const std::string& s) { w.bytes(name, s); }
  void i64(const char* name, std::int64_t v) { w.i64(name, v); }
  void f64(const char* name, double v) { w.f64(name, v); }
  void flag(const char* name, bool v) { w.i64(name, v ? 1 : 0); }
  std::uint64_t count(const char* name, std::size_t n) {
    w.i64(name, static_cast<std::int64_t>(n));
    return n;
  }
  template <class V>
  void array(const char* name, const V& v, std::uint64_t) { w.array(name, v); }
  bool optional(const char*, bool present) { return present; }
};

struct Get {
  const Sections& d;
  void bytes(const char* name, std::string& s) { s = d.bytes(name); }
  void i64(const char* name, std::int64_t& v) { v = d.i64(name); }
  void f64(const char* name, double& v) { v = d.f64(name); }
  void flag(const char* name, bool& v) { v = d.i64(name) != 0; }
  std::uint64_t count(const char* name, std::size_t) {
    const std::int64_t n = d.i64(name);
    if (n < 0) d.fail(std::string("section '") + name + "' holds a negative count (" + std::to_string(n) + ")");
    return static_cast<std::uint64_t>(n);
  }
  template <class V>
  void array(const char* name, V& v, std::uint64_t n) { d.array(name, n, v); }
  bool optional(const char* first, bool& present) {
    present = d.has(first);
    return present;
  }
};

std::string encode(const Checkpoint& cp) {
  ByteWriter w;
  w.buffer().reserve(kHeaderSize + kTrailerSize + cp.scene_toml.size() + cp.x.size() * 60 + 1024 +
                     cp.analysis_state.size());
  w.raw(kMagic, sizeof(kMagic));
  w.u32(kFormatVersion);
  Put put{SectionWriter(w)};
  each_section(put, cp);
  const auto* p = reinterpret_cast<const unsigned char*>(w.bytes().data());
  w.u32(crc_of(p, w.size()));
  return std::move(w.buffer());
}

// A Checkpoint whose arrays disagree would be written fine and then refused
// on restart, when the run it came from is gone; refuse it while the caller
// can still see the bug.
void check_consistent(const Checkpoint& cp) {
  const std::size_t n = cp.x.size();
  Checkpoint::each_particle_array([n](const char* name, const auto& v) {
    if (v.size() != n)
      throw std::invalid_argument(std::string("write_checkpoint: ") + name + " has " + std::to_string(v.size()) +
                                  " entries but x has " + std::to_string(n));
  }, cp);
}

[[noreturn]] void io_fail(const std::string& path, const std::string& what, int err) {
  throw IoError("cannot write checkpoint '" + path + "': " + what + ": " + std::strerror(err));
}

// Removes our temporary file so that a failed write leaves the directory as
// it was; `err` is taken before close/unlink can overwrite errno.
[[noreturn]] void abandon(const std::string& path, const std::string& tmp, int fd, const std::string& what,
                          int err) {
  if (fd >= 0) ::close(fd);
  ::unlink(tmp.c_str());
  io_fail(path, what, err);
}

// Makes the checkpoint now at `path` the previous one before `tmp` replaces
// it. A hard link keeps `path` in place throughout, so at every moment both
// names hold a complete file (or `path` does not exist yet); the link goes
// to a temporary name first so that the previous one is replaced atomically
// too. Filesystems without hard links get a rename, which leaves a moment
// with only the previous name: the reader falls back to it then.
void keep_as_previous(const std::string& path, const std::string& tmp) {
  if (::access(path.c_str(), F_OK) != 0) return;  // the first checkpoint of a run
  const std::string prev = previous_checkpoint_path(path);
  const std::string prev_tmp = prev + ".tmp";
  ::unlink(prev_tmp.c_str());
  if (::link(path.c_str(), prev_tmp.c_str()) == 0) {
    if (std::rename(prev_tmp.c_str(), prev.c_str()) != 0) {
      const int err = errno;
      ::unlink(prev_tmp.c_str());
      abandon(path, tmp, -1, "cannot rename '" + prev_tmp + "' to '" + prev + "'", err);
    }
    return;
  }
  if (std::rename(path.c_str(), prev.c_str()) != 0)
    abandon(path, tmp, -1, "cannot keep the previous checkpoint as '" + prev + "'", errno);
}

// ---------------------------------------------------------------- reading

// The checks of the file as a whole; the sections then check themselves.
Sections decode(const std::string& path, const std::vector<unsigned char>& file) {
  auto fail = [path](const std::string& what) { throw InputError("checkpoint '" + path + "': " + what); };
  const std::size_t size = file.size();
  if (size == 0) fail("file is empty");
  // A file cut inside the magic is still recognisably ours: call it truncated.
  if (std::memcmp(file.data(), kMagic, std::min(size, sizeof(kMagic))) != 0)
    fail("not a spheroshear checkpoint (wrong magic bytes)");
  if (size < kHeaderSize + kTrailerSize)
    fail("file is truncated (" + std::to_string(size) + " bytes, shorter than the header)");
  const auto version = static_cast<std::uint32_t>(load_le(file.data() + sizeof(kMagic), 4));
  if (version != kFormatVersion)
    fail("format version " + std::to_string(version) + " is not supported (this build reads version " +
         std::to_string(kFormatVersion) + ")");
  const std::size_t body = size - kTrailerSize;
  const auto stored = static_cast<std::uint32_t>(load_le(file.data() + body, 4));
  if (crc_of(file.data(), body) != stored) fail("checksum mismatch, the file is corrupt or truncated");
  // The checksum only proves the bytes are what some writer produced; the
  // sections check their bounds anyway so that a buggy or hostile writer
  // cannot make the reader run off the buffer.
  return Sections(file.data(), kHeaderSize, body, fail);
}

// A file that passes the checksum can still come from a buggy writer or a
// run that had already gone bad: refuse values no engine state can hold,
// naming the section and the first offending entry.
template <class Fail>
void validate_values(Fail fail, const Checkpoint& cp) {
  auto finite = [&](const char* name, double v) {
    if (!std::isfinite(v)) fail(std::string("section '") + name + "' is not finite");
  };
  auto positive = [&](const char* name, double v) {
    if (!(v > 0) || !std::isfinite(v)) fail(std::string("section '") + name + "' must be positive and finite");
  };
  auto nonnegative = [&](const char* name, std::int64_t v) {
    if (v < 0) fail(std::string("section '") + name + "' is negative (" + std::to_string(v) + ")");
  };
  nonnegative("step", cp.step);
  nonnegative("samples_written", cp.samples_written);
  nonnegative("frames_written", cp.frames_written);
  nonnegative("crossing_events", cp.crossing_events);
  nonnegative("neighbor_rebuilds", cp.neighbor_rebuilds);
  finite("time", cp.time);
  finite("strain_total", cp.strain_total);
  finite("strain_offset", cp.strain_offset);
  positive("lx", cp.lx);
  positive("ly", cp.ly);
  auto each = [&](const char* name, const std::vector<double>& v, auto ok, const char* want) {
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!ok(v[i]))
        fail(std::string("section '") + name + "' entry " + std::to_string(i) + " is " + std::to_string(v[i]) +
               ", expected " + want);
  };
  const auto is_finite = [](double v) { return std::isfinite(v); };
  each("x", cp.x, is_finite, "a finite number");
  each("y", cp.y, is_finite, "a finite number");
  each("theta", cp.theta, is_finite, "a finite number");
  each("ux", cp.ux, is_finite, "a finite number");
  each("uy", cp.uy, is_finite, "a finite number");
  each("radius", cp.radius, [](double v) { return v > 0 && std::isfinite(v); }, "a positive number");
  each("half_length", cp.half_length, [](double v) { return v >= 0 && std::isfinite(v); }, "a number >= 0");
  for (const auto* ref : {&cp.ref_x, &cp.ref_y, &cp.ref_ux, &cp.ref_uy})
    each("ref_*", *ref, is_finite, "a finite number");
}

std::vector<unsigned char> read_file(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw IoError("cannot open checkpoint '" + path + "': " + std::strerror(errno));
  std::vector<unsigned char> data;
  unsigned char chunk[1 << 16];
  std::size_t got;
  while ((got = std::fread(chunk, 1, sizeof(chunk), f)) > 0) data.insert(data.end(), chunk, chunk + got);
  const int err = errno;
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw IoError("cannot read checkpoint '" + path + "': " + std::strerror(err));
  return data;
}

}  // namespace

void write_checkpoint(const std::string& path, const Checkpoint& cp, bool keep_previous) {
  check_consistent(cp);
  const std::string data = encode(cp);

  // Same directory as the target, so that rename() is atomic (no
  // cross-filesystem copy) and the directory fsync below covers both names.
  const std::string tmp = path + ".tmp";
  // A stale .tmp from a killed run is simply overwritten (O_TRUNC).
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  // Nothing of ours to clean up: whatever blocks the name is not our file.
  if (fd < 0) io_fail(path, "cannot create '" + tmp + "'", errno);

  // Unbuffered write(2) rather than stdio: there is no user-space buffer to
  // fflush, and a short write (disk full, quota, file size limit) is seen at
  // the call that caused it rather than at fclose.
  const char* p = data.data();
  std::size_t left = data.size();
  while (left > 0) {
    const ssize_t w = ::write(fd, p, left);
    if (w < 0 && errno == EINTR) continue;
    // write() returning 0 for a regular file means no space, without errno.
    if (w <= 0) abandon(path, tmp, fd, "cannot write '" + tmp + "'", w < 0 ? errno : ENOSPC);
    p += w;
    left -= static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0) abandon(path, tmp, fd, "cannot sync '" + tmp + "'", errno);
  // NFS and some FUSE filesystems report deferred write errors only here.
  if (::close(fd) != 0) abandon(path, tmp, -1, "cannot close '" + tmp + "'", errno);
  if (keep_previous) keep_as_previous(path, tmp);
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    abandon(path, tmp, -1, "cannot rename '" + tmp + "' over it", errno);

  // Without this the rename itself may not survive a power cut, leaving the
  // old checkpoint (or none) after a "successful" write. The new file is in
  // place by now, so a failure here is reported but nothing is undone.
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  const std::string dir = parent.empty() ? std::string(".") : parent.string();
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) io_fail(path, "written, but cannot open directory '" + dir + "' to sync it", errno);
  // EINVAL: the filesystem does not support syncing directories; nothing
  // more can be done there.
  if (::fsync(dfd) != 0 && errno != EINVAL) {
    const int err = errno;
    ::close(dfd);
    io_fail(path, "written, but syncing directory '" + dir + "' failed", err);
  }
  ::close(dfd);
}

Checkpoint read_checkpoint(const std::string& path) {
  const std::vector<unsigned char> file = read_file(path);
  const Sections d = decode(path, file);
  Checkpoint cp;
  Get get{d};
  each_section(get, cp);
  return cp;
}

void validate_checkpoint(const Checkpoint& cp, const std::string& path) {
  validate_values([&](const std::string& what) { throw InputError("checkpoint '" + path + "': " + what); }, cp);
}

std::string previous_checkpoint_path(const std::string& path) {
  const std::filesystem::path p(path);
  return (p.parent_path() / (p.stem().string() + ".prev" + p.extension().string())).string();
}

CheckpointChoice read_checkpoint_or_previous(const std::string& path) {
  const std::string prev = previous_checkpoint_path(path);
  std::string why;
  try {
    Checkpoint cp = read_checkpoint(path);
    validate_checkpoint(cp, path);
    return {std::move(cp), path, ""};
  } catch (const InputError& e) {
    why = e.what();
  } catch (const IoError& e) {
    // A missing file is the moment between two renames on a filesystem
    // without hard links; anything else (permissions) is not ours to work around.
    if (::access(path.c_str(), F_OK) == 0 || ::access(prev.c_str(), F_OK) != 0) throw;
    why = "checkpoint '" + path + "' is missing";
  }
  if (::access(prev.c_str(), F_OK) != 0) throw InputError(why + "; there is no previous checkpoint '" + prev + "'");
  try {
    Checkpoint cp = read_checkpoint(prev);
    validate_checkpoint(cp, prev);
    return {std::move(cp), prev, why};
  } catch (const std::runtime_error& e) {
    throw InputError(why + "; the previous checkpoint is unusable too: " + e.what());
  }
}

}  // namespace spheroshear
