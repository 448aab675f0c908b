// LLVM's OpenMP runtime (libomp, the host threads' runtime of g++ and clang
// builds: cmake/OpenMPRuntime.cmake) registers each process in a shared
// memory file named after its pid and uid, /dev/shm/__KMP_REGISTERED_LIB_<pid>_<uid>,
// and removes it at exit. A process killed with SIGKILL (a batch system's
// hard kill, the OOM killer, a test that kills runs on purpose) leaves its
// file behind, and a later process that is given the same pid opens it in
// place of a new one: an empty file (the kill came between its creation and
// its sizing) ends that process by SIGBUS when the runtime reads it, and one
// naming an address that happens to be mapped stops it with "OMP: Error #15
// ... unknown library already initialized". Containers, which reuse pids
// quickly, make this a matter of hours, not years.
//
// Before the runtime starts (it does on the first OpenMP call, after the
// static constructors), no file can be this process's own: remove any by
// its name. A live process of the same pid and uid in another pid namespace
// that shares /dev/shm loses nothing it needs (the runtime reads the file
// only at start-up, and at exit removes only a file that holds its own
// registration).
//
// Compiled into every program that links the OpenMP runtime (an interface
// source of spheroshear_openmp), so tests and benchmarks get it too; a
// no-op with libgomp, which keeps no such file.
#include <sys/mman.h>
#include <unistd.h>

#include <cstdio>

namespace {

// Priority 102: after the CPU-target check (101), before every default one.
__attribute__((constructor(102))) void remove_stale_openmp_registration() {
  char name[64];
  const int len = std::snprintf(name, sizeof name, "/__KMP_REGISTERED_LIB_%d_%d", static_cast<int>(getpid()),
                                static_cast<int>(getuid()));
  if (len > 0 && len < static_cast<int>(sizeof name)) shm_unlink(name);
}

}  // namespace
