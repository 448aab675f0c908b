// Engine: owns the particle arrays, the box and strain, the neighbor list,
// and advances the state by whole time steps by launching the kernels.
//
// One step (Heun; Euler skips the second stage), see docs/ARCHITECTURE.md:
//   1. list check at S(t): rebuild if the displacement bound reaches the skin
//      or a rebuild is pending (strain wrap, restore);
//   2. forces at S(t), box at gamma(t)            -> k1, predictor S*
//   3. list check at S*, box at gamma(t + dt)      (rebuild on S* if needed)
//   4. forces at S*                                -> corrector S(t + dt), wrap
//   5. step += 1; strain = step * shear_rate * dt; gamma = wrap(gamma0 + strain)
//      and a pending rebuild when gamma wrapped.
// Stages 2 and 4 are one parallel region each (pair forces, then per particle:
// gather, advance, rebuild-test term), so the list checks of 3 and of the next
// step's 1 cost no pass of their own; see docs/performance.md.
// The strain is recomputed from the integer step count, never accumulated,
// so 10^10-step runs lose no precision. The engine does no I/O and knows
// nothing of scenes: host/setup/simulation.cpp builds it from one.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <type_traits>
#include <vector>

#include "host/engine/model.hpp"
#include "host/engine/types.hpp"
#include "kernels/forces.hpp"
#include "kernels/laws.hpp"

namespace spheroshear {

// Which launcher runs the kernels. Kokkos exists only in a build with
// -DSPHEROSHEAR_ENABLE_KOKKOS=ON, Offload (OpenMP target offload, data
// resident on the device) only with -DSPHEROSHEAR_ENABLE_OFFLOAD=ON. The
// default comes from the environment variable SPHEROSHEAR_BACKEND
// (serial | openmp | kokkos | offload), else openmp, so the same test
// programs run on every backend of a build. threads = 0 means the serial
// launcher whatever the backend.
enum class Backend { Serial, OpenMP, Kokkos, Offload };
Backend default_backend();
bool backend_available(Backend b);
const char* to_string(Backend b);
// The backend of a name as to_string writes it; nothing for any other name.
std::optional<Backend> backend_from_name(std::string_view name);

struct EngineParams {
  Method method = Method::Heun;
  ContactLaw law = ContactLaw::Harmonic;
  Precision precision = Precision::Double;  // of the pair force kernel (physics.precision)
  double shear_rate = 0;
  double dt = 0.02;        // fixed step; adaptive: first step and schedule unit (tick)
  double tolerance = 1e-3; // adaptive: local error bound per step, units of 2 R_s
  double dt_min = 1e-6, dt_max = 0.1;  // adaptive: step bounds
  double skin = 0.3;
  double lx = 1, ly = 1;
  double gamma0 = 0;       // Lees-Edwards strain coordinate at step 0
  double dI_over_I = 0;    // of the particles' common asphericity
  bool rods = true;        // false: disks (alpha = 0), no spine, no rotation
  bool mono = false;       // one radius / half-length for all particles
  bool spatial_sort = true; // store particles in cell order (results do not depend on it)
  int threads = 1;         // OpenMP threads (offload: of the host's list builds); 0 = serial launcher
  Backend backend = default_backend();  // with threads > 0: OpenMP, Kokkos or Offload
  // OpenMP backend: the threads live across the stages of a step (a team,
  // kernels/team.hpp); false: an OpenMP parallel region per launch, kept as
  // the team's comparison in bench/. Results are the same either way.
  bool thread_team = true;
};

// Where the current Verlet list was built: enough to rebuild the identical
// list after a restart (positions, orientations and the strain of the build).
struct NeighborReference {
  std::vector<double> x, y, ux, uy;
  std::int64_t step = 0;       // step whose strain the build used
  double time = 0;             // adaptive: the time whose strain the build used
  bool valid = false;
  bool pending = false;        // a rebuild was due before the next step (strain wrap)
};

// The total of a per-particle sum: counts in 64 bits.
template <class T>
using SampleTotal = std::conditional_t<std::is_integral_v<T>, std::int64_t, double>;

// A sample: the pair sums of kernels/forces.hpp MeasureSums as totals
// (energy: total elastic energy; wxx..wyy: virial sum_pairs d_a F_b;
// contacts, contacts_bs, parallel_contacts: pairs), then the per-particle means.
struct Measurement : MeasureSums<SampleTotal> {
  double mean_omega = 0;                     // mean dtheta/dt over particles
  double mean_cos2 = 0, mean_sin2 = 0;       // (1/N) sum cos 2theta, sin 2theta
};

// The controller of the adaptive Heun-Euler integrator (Method::Adaptive),
// all a resumed run needs besides the state: the time, the last schedule
// tick landed on, the next step to try and the counters.
struct AdaptiveState {
  double time = 0;
  std::int64_t tick = 0;
  double dt = 0;                    // step the controller proposes next
  std::int64_t rejected = 0;        // rejected attempts so far
  std::int64_t dt_min_accepts = 0;  // steps accepted at dt_min with error > tolerance
};

class Engine {
 public:
  Engine(const EngineParams& params, ParticleState state, std::int64_t step = 0);
  ~Engine();
  Engine(Engine&&) noexcept;
  Engine& operator=(Engine&&) noexcept;

  void step();
  void steps(std::int64_t n);
  // Advances to schedule tick `tick` (time tick * dt): fixed methods take
  // tick - step_count() steps; the adaptive method takes accepted steps of
  // its own size, the last one clipped so that the time is exactly tick * dt.
  void advance_to(std::int64_t tick);
  // Schedule position: step_count() for fixed methods; for the adaptive
  // method the last tick landed on.
  std::int64_t tick() const;
  AdaptiveState adaptive_state() const;
  void set_adaptive_state(const AdaptiveState& a);  // after construction (resume)
  // Force evaluations of the integrator stages so far (cost measure that has
  // no timing noise: 1 per Euler step, 2 per Heun step or adaptive attempt).
  std::int64_t force_evaluations() const;

  // Makes the list valid for the current state (what the next step would do
  // anyway, so calling it never changes the trajectory).
  void prepare();
  // Forces and torques of the current state into forces_x() etc.
  void compute_forces();
  // Sampled quantities of the current state (calls prepare()).
  Measurement measure();

  // Forces a list rebuild before the next force evaluation.
  void request_rebuild();
  // Changes the OpenMP thread count between steps (the OpenMP backend, from
  // and to >= 1 thread; anything else throws std::invalid_argument). The
  // bands are laid out again from the current list rows, so the trajectory
  // is bitwise the same as with any fixed count (host/app/tuning.hpp uses this).
  void set_threads(int threads);
  // Restores a list reference from a checkpoint: the next prepare() rebuilds
  // the list from it, exactly as the original run had it.
  void restore_reference(const NeighborReference& ref);
  NeighborReference reference() const;  // a copy, with the pending-rebuild flag

  const EngineParams& params() const;
  // The offload backend copies the state (and below, the forces) back from
  // the device when these are called: a reference is current until the next
  // step, compute_forces() or measure().
  const ParticleState& state() const;
  ParticleState& mutable_state();  // tests; call request_rebuild() after edits
  std::int64_t step_count() const;
  double strain() const;  // total strain since step 0: step * shear_rate * dt (adaptive: time * rate)
  double gamma() const;   // Lees-Edwards strain coordinate in (-Lx/2Ly, Lx/2Ly]
  double gamma_at(std::int64_t step) const;
  double time() const;
  std::int64_t rebuilds() const;
  void set_rebuilds(std::int64_t n);
  std::int64_t crossing_events() const;  // contacts with r = 0 evaluated so far
  void set_crossing_events(std::int64_t n);

  const std::vector<double>& forces_x() const;
  const std::vector<double>& forces_y() const;
  const std::vector<double>& torques() const;
  // Neighbors of i in the current list (tests compare these as sets).
  std::vector<int> neighbors(int i) const;
  // Particle id stored at each index (spatial sorting; diagnostics and tests).
  const std::vector<int>& storage_order() const;
  // Pairs in the current Verlet list (each pair once).
  std::int64_t list_pairs() const;
  // Velocities of the current state (needs compute_forces() first).
  void velocities(std::vector<double>& vx, std::vector<double>& vy, std::vector<double>& w) const;

  struct Data;

 private:
  std::unique_ptr<Data> d_;
};

// Minimum box side for a unique minimum image: twice the largest
// centre-to-centre list range.
double minimum_box_side(const ParticleState& s, double skin);

}  // namespace spheroshear
