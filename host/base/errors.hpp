// Error types of the host layer and the exit codes they map to.
//
// Every user-facing failure is one of these, so the command line can turn it
// into a clear message and a distinct exit code (see docs/scene.md):
//   InputError     -> 2  bad scene, flag or checkpoint content
//   NumericalError -> 3  the simulation produced a non-finite value
//   IoError        -> 4  a file could not be written or read
// Interrupted runs exit with 130 after writing a checkpoint (host/app/run.cpp).
#pragma once

#include <stdexcept>
#include <string>

namespace spheroshear {

enum ExitCode : int {
  kExitOk = 0,
  kExitBadInput = 2,
  kExitNumerical = 3,
  kExitIo = 4,
  kExitInterrupted = 130,
};

struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct NumericalError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct IoError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace spheroshear
