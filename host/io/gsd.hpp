// GSD trajectory files in the HOOMD-blue schema (gsd, freud and OVITO read them).
//
// Owns the GSD file layer (version 2.0 header, index, name list, chunks) and
// the hoomd schema: configuration/box (tilt xy carries the Lees-Edwards strain
// offset), particles/position, orientation (quaternion about z), typeid,
// types, type_shapes (thin rounded rectangles so OVITO draws spherocylinders;
// spheres when A = 0), and float64 per-particle extras under log/particles/...
// (plus exact float64 positions, angles and box for restarts).
// It knows nothing of the simulation: callers fill a GsdFrame.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace spheroshear {

struct GsdFrame {
  std::uint64_t step = 0;
  // Simulation box [0, lx) x [0, ly) with Lees-Edwards offset xy * ly for the
  // image at y + ly. The writer maps positions into HOOMD's centred, tilted box
  // (x in [-lx/2 + xy*y, lx/2 + xy*y), y in [-ly/2, ly/2)); the reader maps back.
  double lx = 0, ly = 0, xy = 0;
  std::vector<double> x, y, theta;     // theta: spine angle to x, radians
  std::vector<std::uint32_t> type_id;  // index into types
  std::vector<std::string> types;      // e.g. {"small", "big"}
  std::vector<double> type_radius;     // cap radius R per type
  std::vector<double> type_half_length;  // spine half-length A per type
  // Extra per-particle float64 data: (name, values) with values.size() a
  // multiple of N (columns = size / N); written as log/particles/<name>.
  std::vector<std::pair<std::string, std::vector<double>>> extras;
  // Extra per-frame float64 scalars written as log/<name>.
  std::vector<std::pair<std::string, double>> log_scalars;
};

class GsdWriter {
 public:
  // Creates (truncate = true) or appends to `path`. Throws IoError.
  GsdWriter(const std::string& path, bool truncate);
  ~GsdWriter();
  GsdWriter(const GsdWriter&) = delete;
  GsdWriter& operator=(const GsdWriter&) = delete;
  // Writes one frame and commits it (index flushed, fsync) so that a crash
  // after the call returns leaves a readable file with this frame in it.
  void write_frame(const GsdFrame& frame);
  std::uint64_t frames() const;

 private:
  struct Impl;
  Impl* impl_;
};

// Number of frames in a GSD file. Throws IoError / InputError (not GSD).
std::uint64_t gsd_frame_count(const std::string& path);
// Reads frame `index` (-1 = last); chunks absent from that frame take their
// value from frame 0 as the hoomd schema says. Throws InputError naming the
// file and the missing chunk.
GsdFrame read_gsd_frame(const std::string& path, std::int64_t index);

}  // namespace spheroshear
