// The GSD file layer (host/io/gsd_file.hpp): byte layout, reading the index
// and name list, and the crash-safe commit of frames.
//
// Crash safety follows gsd.c's commit order: a frame's chunk data goes to the
// end of the file first and is synced, and only then do index entries point
// at it. Readers count frames from the index alone, so a process killed at
// any point leaves exactly the frames whose entries were written. A frame
// that adds chunk names or outgrows the index commits with one header write
// that switches to fresh copies of name list and index at the end of the
// file, so a torn write never leaves names without entries behind.
#include "host/io/gsd_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "host/base/errors.hpp"

namespace spheroshear::gsd_file {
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

constexpr std::uint32_t kFileVersion = make_version(2, 0);

// ---------------------------------------------------------------- raw I/O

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

}  // namespace

std::string errno_text() { return std::strerror(errno); }

std::string fixed_string(const unsigned char* p, std::size_t n) {
  const char* c = reinterpret_cast<const char*>(p);
  return std::string(c, strnlen(c, n));
}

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

[[noreturn]] void io_fail(const std::string& path, const std::string& what) {
  throw IoError("GSD file " + path + ": " + what);
}
[[noreturn]] void input_fail(const std::string& path, const std::string& what) {
  throw InputError("GSD file " + path + ": " + what);
}

void Fd::reset(int fd) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = fd;
}

const Entry* Layout::find(std::uint64_t frame, const std::string& name) const {
  auto id = ids.find(name);
  if (id == ids.end()) return nullptr;
  auto it = by_key.find({frame, id->second});
  return it == by_key.end() ? nullptr : &entries[it->second];
}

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

// ---------------------------------------------------------------- writing

FileWriter::FileWriter(const std::string& path, bool truncate, const std::string& schema,
                       std::uint32_t schema_version)
    : path_(path) {
  if (truncate)
    create(schema, schema_version);
  else
    open_existing(schema, schema_version);
}

void FileWriter::require_usable() const {
  if (broken_) io_fail(path_, "an earlier write failed; the writer must be reopened");
}

std::optional<ChunkBytes> FileWriter::opened_frame0(const std::string& name) const {
  const auto it = opened_frame0_.find(name);
  if (it == opened_frame0_.end()) return std::nullopt;
  const Entry& e = it->second;
  return ChunkBytes{e.type, e.n, e.m, read_chunk(fd_.get(), e, path_, name)};
}

// The empty file is built under a temporary name and renamed into place, so
// a crash while creating leaves the old file or a complete empty one, never
// a header without its index and name list.
void FileWriter::create(const std::string& schema, std::uint32_t schema_version) {
  const std::string tmp = path_ + ".tmp" + std::to_string(::getpid());
  fd_.reset(::open(tmp.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (fd_.get() < 0) io_fail(path_, "cannot create " + tmp + ": " + errno_text());
  try {
    header_ = Header{};
    header_.gsd_version = kFileVersion;
    header_.schema_version = schema_version;
    header_.application = "spheroshear";
    header_.schema = schema;
    header_.index_location = kHeaderBytes;
    header_.index_allocated = kInitialIndexEntries;
    header_.namelist_location = kHeaderBytes + kInitialIndexEntries * kEntryBytes;
    header_.namelist_blocks = kInitialNamelistBytes / kNameBlockBytes;
    std::vector<unsigned char> init(
        kHeaderBytes + kInitialIndexEntries * kEntryBytes + kInitialNamelistBytes, 0);
    const auto hb = encode(header_);
    std::memcpy(init.data(), hb.data(), hb.size());
    pwrite_all(fd_.get(), init.data(), init.size(), 0, path_, "initial header");
    sync_fd(fd_.get(), path_);
    if (::rename(tmp.c_str(), path_.c_str()) != 0)
      io_fail(path_, "cannot create (rename from " + tmp + "): " + errno_text());
    file_size_ = init.size();
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  sync_parent_dir(path_);
}

void FileWriter::open_existing(const std::string& schema, std::uint32_t schema_version) {
  fd_.reset(::open(path_.c_str(), O_RDWR | O_CLOEXEC));
  if (fd_.get() < 0) {
    if (errno == ENOENT) return create(schema, schema_version);
    io_fail(path_, "cannot open for appending: " + errno_text());
  }
  if (file_size_of(fd_.get(), path_) == 0) return create(schema, schema_version);
  const Layout L = read_layout(fd_.get(), path_);
  if (L.header.gsd_version < make_version(2, 0))
    input_fail(path_, "appending to GSD 1.x files is not supported");
  if (L.header.schema != schema)
    input_fail(path_, "schema is '" + L.header.schema + "', not '" + schema + "'");
  header_ = L.header;
  // A writer killed inside a frame leaves its chunk data (and maybe a new
  // index copy) after the last committed byte, unreferenced. Cut the file
  // back to that byte, where an uninterrupted writer stands after the same
  // frames, so a resumed run appends to the same offsets and its trajectory
  // is byte-identical to one never interrupted. Committed: the current
  // index and name list blocks and every indexed chunk (read_layout checked
  // all of them against the file size).
  std::uint64_t committed =
      std::max(header_.index_location + header_.index_allocated * kEntryBytes,
               header_.namelist_location + header_.namelist_blocks * kNameBlockBytes);
  for (const Entry& e : L.entries) committed = std::max(committed, e.location + e.n * e.m * type_size(e.type));
  file_size_ = L.file_size;
  if (committed < file_size_) {
    if (::ftruncate(fd_.get(), static_cast<off_t>(committed)) != 0)
      io_fail(path_, "cannot cut off the torn frame after the last committed one: " + errno_text());
    sync_fd(fd_.get(), path_);
    file_size_ = committed;
  }
  for (std::size_t i = 0; i < L.names.size(); ++i) {
    namelist_ += L.names[i];
    namelist_.push_back('\0');
    ids_.emplace(L.names[i], static_cast<std::uint16_t>(i));
  }
  names_ = L.names.size();
  entries_ = L.entries.size();
  frames_ = L.frames;
  // Readers stop at the first empty index slot, so bytes after it are
  // invisible now, but entries written in place below would make the slot
  // after them readable: a file from elsewhere (or a damaged one) with
  // garbage there would turn unreadable on append (found by fuzz_gsd).
  // Clear the unused tail once; readers see no change.
  const std::uint64_t tail = (header_.index_allocated - entries_) * kEntryBytes;
  if (tail > 0) {
    const std::uint64_t at = header_.index_location + entries_ * kEntryBytes;
    std::vector<unsigned char> old_tail(tail);
    if (pread_some(fd_.get(), old_tail.data(), tail, at, path_, "index") != tail)
      io_fail(path_, "index cut short");
    if (std::any_of(old_tail.begin(), old_tail.end(), [](unsigned char c) { return c != 0; })) {
      std::fill(old_tail.begin(), old_tail.end(), 0);
      pwrite_all(fd_.get(), old_tail.data(), tail, at, path_, "index tail");
      sync_fd(fd_.get(), path_);
    }
  }
  for (const Entry& e : L.entries)
    if (e.frame == 0) opened_frame0_.emplace(L.names[e.id], e);
}

void FileWriter::commit(const std::vector<Chunk>& chunks) {
  require_usable();
  try {
    // Ids of names this frame introduces follow the ones already in the file.
    std::string new_names;
    std::vector<Entry> frame_entries;
    std::uint64_t next_id = names_;
    std::unordered_map<std::string, std::uint16_t> added;
    std::uint64_t offset = file_size_;
    std::vector<unsigned char> data;
    for (const Chunk& c : chunks) {
      std::uint16_t id;
      if (auto it = ids_.find(c.name); it != ids_.end()) {
        id = it->second;
      } else {
        if (next_id >= kNoId) io_fail(path_, "name list full (65535 names)");
        id = static_cast<std::uint16_t>(next_id++);
        added.emplace(c.name, id);
        new_names += c.name;
        new_names.push_back('\0');
      }
      frame_entries.push_back(Entry{frames_, c.data.n, offset + data.size(), c.data.m, id,
                                    c.data.type, 0});
      data.insert(data.end(), c.data.bytes.begin(), c.data.bytes.end());
    }
    // gsd finds chunks by binary search over (frame, id).
    std::sort(frame_entries.begin(), frame_entries.end(),
              [](const Entry& a, const Entry& b) { return a.id < b.id; });

    // 1. Chunk data, synced before anything can point at it.
    pwrite_all(fd_.get(), data.data(), data.size(), file_size_, path_, "chunk data");
    std::uint64_t end = file_size_ + data.size();
    sync_fd(fd_.get(), path_);

    // 2. Commit.
    commit_entries(frame_entries, new_names, end);

    namelist_ += new_names;
    for (auto& [name, id] : added) ids_.emplace(name, id);
    names_ = next_id;
    entries_ += frame_entries.size();
    file_size_ = end;
    ++frames_;
  } catch (...) {
    broken_ = true;
    throw;
  }
}

// A frame that brings new names or outgrows the index gets a fresh copy of
// the name list and of the index (old entries plus this frame's) at the end
// of the file, and one header write switches to both: names written in
// place ahead of their entries would, after a crash, be orphans, and
// gsd.hoomd 2.7 fails on log/ names absent from frame 0. Other frames just
// write their entries after the last committed one.
void FileWriter::commit_entries(const std::vector<Entry>& frame_entries,
                                const std::string& new_names, std::uint64_t& end) {
  const std::uint64_t needed =
      std::max(entries_ + frame_entries.size(), frames_ + 1);
  std::vector<unsigned char> eb(frame_entries.size() * kEntryBytes);
  for (std::size_t i = 0; i < frame_entries.size(); ++i)
    encode(frame_entries[i], eb.data() + i * kEntryBytes);
  if (!new_names.empty() || needed > header_.index_allocated) {
    Header next = header_;
    if (!new_names.empty()) {
      const std::string all = namelist_ + new_names;
      std::uint64_t capacity = header_.namelist_blocks * kNameBlockBytes;
      capacity = std::max(capacity, kNameBlockBytes);  // a file from elsewhere may declare none
      while (all.size() + 1 > capacity) capacity *= 2;  // keeps a final NUL
      std::vector<unsigned char> block(capacity, 0);
      std::memcpy(block.data(), all.data(), all.size());
      pwrite_all(fd_.get(), block.data(), block.size(), end, path_, "name list");
      next.namelist_location = end;
      next.namelist_blocks = capacity / kNameBlockBytes;
      end += capacity;
    }
    // A file from elsewhere may declare an empty index: doubling 0 never
    // grows (found by fuzz_gsd as a hang).
    std::uint64_t alloc = std::max<std::uint64_t>(header_.index_allocated, 1);
    if (needed > alloc)
      while (alloc <= needed) alloc *= 2;  // gsd.c's growth rule
    std::vector<unsigned char> block(alloc * kEntryBytes, 0);
    if (pread_some(fd_.get(), block.data(), entries_ * kEntryBytes,
                   header_.index_location, path_, "index") != entries_ * kEntryBytes)
      io_fail(path_, "index cut short while copying it");
    std::memcpy(block.data() + entries_ * kEntryBytes, eb.data(), eb.size());
    pwrite_all(fd_.get(), block.data(), block.size(), end, path_, "index copy");
    next.index_location = end;
    next.index_allocated = alloc;
    end += block.size();
    sync_fd(fd_.get(), path_);
    const auto hb = encode(next);
    pwrite_all(fd_.get(), hb.data(), hb.size(), 0, path_, "header");
    header_ = next;
  } else {
    pwrite_all(fd_.get(), eb.data(), eb.size(),
               header_.index_location + entries_ * kEntryBytes, path_,
               "index entries");
  }
  sync_fd(fd_.get(), path_);
}

}  // namespace spheroshear::gsd_file
