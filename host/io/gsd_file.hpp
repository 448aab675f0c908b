// The GSD file layer (version 2.0), below the hoomd schema of gsd.cpp: the
// 256-byte header, the index of 32-byte entries sorted by frame then name id,
// the NUL-separated name list and the raw chunk data. Written from the GSD
// specification (glotzerlab/gsd doc/file-layer.rst) so that gsd.hoomd, freud
// and OVITO read what it writes, and it reads files those tools write.
// Internal to host/io: callers use host/io/gsd.hpp.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace spheroshear::gsd_file {

constexpr std::uint32_t make_version(std::uint32_t major, std::uint32_t minor) {
  return (major << 16) | minor;
}

enum GsdType : std::uint8_t {
  kUint8 = 1, kUint16, kUint32, kUint64, kInt8, kInt16, kInt32, kInt64,
  kFloat, kDouble,
};

// Bytes of one value, 0 for an unknown type.
std::uint64_t type_size(std::uint8_t type);
// "float32", ..., or "N (unknown)", for messages.
std::string type_name(std::uint8_t type);

// The NUL-terminated (or n-byte) string at p.
std::string fixed_string(const unsigned char* p, std::size_t n);

// strerror(errno), for messages.
std::string errno_text();

[[noreturn]] void io_fail(const std::string& path, const std::string& what);
[[noreturn]] void input_fail(const std::string& path, const std::string& what);

// An owned file descriptor.
class Fd {
 public:
  explicit Fd(int fd = -1) : fd_(fd) {}
  ~Fd() { reset(); }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }
  void reset(int fd = -1);

 private:
  int fd_;
};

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

struct Entry {
  std::uint64_t frame = 0;
  std::uint64_t n = 0;  // rows
  std::uint64_t location = 0;
  std::uint32_t m = 0;  // columns
  std::uint16_t id = 0;
  std::uint8_t type = 0;
  std::uint8_t flags = 0;
};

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

  const Entry* find(std::uint64_t frame, const std::string& name) const;
};

// Reads and checks header, name list and index (every entry against the
// file size). Throws InputError for what is not a readable GSD file.
Layout read_layout(int fd, const std::string& path);

// The raw bytes of an entry that read_layout() has checked.
std::vector<unsigned char> read_chunk(int fd, const Entry& e, const std::string& path,
                                      const std::string& name);

// A chunk's type, shape and raw bytes in native (little endian) order.
struct ChunkBytes {
  std::uint8_t type;
  std::uint64_t n;
  std::uint32_t m;
  std::vector<unsigned char> bytes;
  bool operator==(const ChunkBytes&) const = default;
};

// A chunk of the frame being written.
struct Chunk {
  std::string name;
  ChunkBytes data;
};

// Appends frames to a GSD file, crash-safe: see the comment at the top of
// gsd_file.cpp.
class FileWriter {
 public:
  // Creates (truncate = true, or a missing or empty file) or opens `path`
  // for appending; an existing file must have `schema`. Throws IoError /
  // InputError.
  FileWriter(const std::string& path, bool truncate, const std::string& schema,
             std::uint32_t schema_version);
  FileWriter(const FileWriter&) = delete;
  FileWriter& operator=(const FileWriter&) = delete;

  // Writes the chunks as the next frame and commits it. After a failure the
  // in-memory view no longer matches the file and every later commit fails.
  void commit(const std::vector<Chunk>& chunks);
  // Throws IoError when an earlier commit failed.
  void require_usable() const;
  std::uint64_t frames() const { return frames_; }
  const std::string& path() const { return path_; }
  // The chunk `name` of frame 0 when the writer opened an existing file that
  // has one (the frame later frames take missing chunks from).
  std::optional<ChunkBytes> opened_frame0(const std::string& name) const;

 private:
  void create(const std::string& schema, std::uint32_t schema_version);
  void open_existing(const std::string& schema, std::uint32_t schema_version);
  // Step 2 of commit(): the entries of this frame (and new names) into the
  // index; `end` is the end of the file and grows with what is appended.
  void commit_entries(const std::vector<Entry>& frame_entries, const std::string& new_names,
                      std::uint64_t& end);

  std::string path_;
  Fd fd_;
  Header header_;
  std::uint64_t file_size_ = 0;
  std::string namelist_;  // bytes in use: names, each NUL terminated
  std::unordered_map<std::string, std::uint16_t> ids_;
  std::uint64_t names_ = 0;    // ids handed out, the next one is this
  std::uint64_t entries_ = 0;  // committed index entries
  std::uint64_t frames_ = 0;
  std::unordered_map<std::string, Entry> opened_frame0_;  // frame 0 of an opened file
  bool broken_ = false;
};

}  // namespace spheroshear::gsd_file
