// Checkpoints: the complete dynamical state, written so that a resumed run
// continues bit for bit where the original would have gone.
//
// Binary, little-endian, with a magic, a format version, named sections
// (host/io/sections.hpp) and a checksum over the payload. Written
// atomically (temporary file, fsync, rename, fsync of the directory), so a
// crash, kill or full disk leaves the previous checkpoint readable. Reading
// validates everything and throws InputError naming the file and what is
// wrong.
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
  // Where the Verlet list in use was built (host/engine/engine.hpp NeighborReference),
  // so the resumed run rebuilds the identical list and stays bitwise exact.
  bool ref_valid = false;
  bool ref_pending = false;
  std::int64_t ref_step = 0;
  std::vector<double> ref_x, ref_y, ref_ux, ref_uy;  // empty or length n
  // Adaptive integrator (integrator.method = "adaptive"; host/engine/engine.hpp
  // AdaptiveState): written only when has_adaptive, so fixed-step
  // checkpoints are unchanged. `step` counts accepted steps, `time` is exact.
  bool has_adaptive = false;
  std::int64_t adaptive_tick = 0;            // last schedule tick landed on
  double adaptive_dt = 0;                    // next step the controller tries
  std::int64_t adaptive_rejected = 0;
  std::int64_t adaptive_dt_min_accepts = 0;
  double ref_time = 0;                       // time of the list build (written only here)
  // Accumulated state of the online analysis (host/analysis/analysis.hpp), opaque here.
  std::string analysis_state;

  // f(section name, cp.array...) for every per-particle section (n_particles
  // entries each), in file order: the writer, the reader and the size check
  // loop over it, and host/setup/simulation.cpp joins it by name with
  // ParticleState::each_array.
  template <class F, class... C>
  static void each_particle_array(F&& f, C&... cp) {
    f("x", cp.x...);
    f("y", cp.y...);
    f("theta", cp.theta...);
    f("ux", cp.ux...);
    f("uy", cp.uy...);
    f("radius", cp.radius...);
    f("half_length", cp.half_length...);
    f("type_id", cp.type_id...);
  }
};

// keep_previous: the checkpoint being replaced stays readable as
// previous_checkpoint_path(path), so a later corruption of the newest one
// (bit rot, a filesystem that lied about fsync) costs one interval, not the run.
void write_checkpoint(const std::string& path, const Checkpoint& cp, bool keep_previous = false);  // IoError
// The file format only: any bit pattern round-trips, so the reader can be
// tested on extreme values. What a run resumes from is checked too:
Checkpoint read_checkpoint(const std::string& path);  // InputError / IoError
// InputError naming the section and entry for values no engine state holds
// (non-finite coordinates, non-positive sizes or box, negative counters).
void validate_checkpoint(const Checkpoint& cp, const std::string& path);

// "DIR/checkpoint.bin" -> "DIR/checkpoint.prev.bin".
std::string previous_checkpoint_path(const std::string& path);

struct CheckpointChoice {
  Checkpoint checkpoint;
  std::string path;     // the file it came from
  std::string problem;  // why `path` is the previous one; empty when it is the newest
};
// The newest checkpoint, or the previous one when the newest is corrupt,
// torn or missing; InputError naming both when neither can be used.
CheckpointChoice read_checkpoint_or_previous(const std::string& path);

}  // namespace spheroshear
