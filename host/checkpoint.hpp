// Checkpoints: the complete dynamical state, written so that a resumed run
// continues bit for bit where the original would have gone.
//
// Binary, little-endian, with a magic, a format version, named sections and a
// checksum over the payload. Written atomically (temporary file, fsync,
// rename, fsync of the directory), so a crash, kill or full disk leaves the
// previous checkpoint readable. Reading validates everything and throws
// InputError naming the file and what is wrong.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace spheroshear {

struct Checkpoint {
  std::string scene_toml;  // the resolved scene of the run
  std::int64_t step = 0;
  double time = 0;
  double strain_total = 0;   // accumulated strain since the start of the run
  double strain_offset = 0;  // Lees-Edwards gamma, kept in (-Lx/2Ly, Lx/2Ly]
  double lx = 0, ly = 0;
  std::vector<double> x, y, theta, ux, uy;  // ux, uy: unit spine vector
  std::vector<double> radius, half_length;
  std::vector<std::int32_t> type_id;
  std::int64_t crossing_events = 0;
  std::int64_t neighbor_rebuilds = 0;
  std::int64_t samples_written = 0;  // timeseries rows written so far
  std::int64_t frames_written = 0;   // trajectory frames written so far
  // Where the Verlet list in use was built (host/engine.hpp NeighborReference),
  // so the resumed run rebuilds the identical list and stays bitwise exact.
  bool ref_valid = false;
  bool ref_pending = false;
  std::int64_t ref_step = 0;
  std::vector<double> ref_x, ref_y, ref_ux, ref_uy;  // empty or length n
  // Adaptive integrator (integrator.method = "adaptive"; host/engine.hpp
  // AdaptiveState): written only when has_adaptive, so fixed-step
  // checkpoints are unchanged. `step` counts accepted steps, `time` is exact.
  bool has_adaptive = false;
  std::int64_t adaptive_tick = 0;            // last schedule tick landed on
  double adaptive_dt = 0;                    // next step the controller tries
  std::int64_t adaptive_rejected = 0;
  std::int64_t adaptive_dt_min_accepts = 0;
  double ref_time = 0;                       // time of the list build
  // Accumulated state of the online analysis (host/analysis.hpp), opaque here.
  std::string analysis_state;
};

void write_checkpoint(const std::string& path, const Checkpoint& cp);  // IoError
Checkpoint read_checkpoint(const std::string& path);  // InputError / IoError

}  // namespace spheroshear
