// Shared pieces of the fuzz harnesses (tests/fuzz/README.md).
//
// A harness feeds one input to a reader. The project's own exceptions
// (InputError, IoError, NumericalError: host/base/errors.hpp) are the expected
// answer to bad input and are swallowed; anything else escaping a reader is
// a bug and aborts with a message, so libFuzzer (or the replay driver) keeps
// the input and the test fails.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "host/base/errors.hpp"

namespace spheroshear::fuzz {

[[noreturn]] inline void bug(const std::string& what) {
  std::fprintf(stderr, "\nfuzz harness: BUG: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

// Runs f(); true when it returned, false when it threw one of the project's
// errors; aborts on any other exception.
template <class F>
bool guarded(const char* what, F&& f) {
  try {
    f();
    return true;
  } catch (const InputError&) {
  } catch (const IoError&) {
  } catch (const NumericalError&) {
  } catch (const std::exception& e) {
    bug(std::string(what) + " threw a non-project exception: " + e.what());
  } catch (...) {
    bug(std::string(what) + " threw something that is not a std::exception");
  }
  return false;
}

// A file of this process for readers that take a path: $TMPDIR, else
// /dev/shm (a RAM disk, so writing each input costs next to nothing).
inline std::string scratch_path(const char* tag) {
  static const std::string dir = [] {
    const char* t = std::getenv("TMPDIR");
    if (t && *t) return std::string(t);
    if (::access("/dev/shm", W_OK) == 0) return std::string("/dev/shm");
    return std::string("/tmp");
  }();
  return dir + "/spheroshear-fuzz-" + std::to_string(::getpid()) + "-" + tag;
}

inline void write_bytes(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) bug("cannot create scratch file " + path);
  if (size && std::fwrite(data, 1, size, f) != size) bug("cannot write scratch file " + path);
  if (std::fclose(f) != 0) bug("cannot close scratch file " + path);
}

// Removes the scratch files when the process ends normally.
struct ScratchFiles {
  std::vector<std::string> paths;
  ~ScratchFiles() {
    for (const auto& p : paths) {
      ::unlink(p.c_str());
      ::unlink((p + ".tmp").c_str());
    }
  }
};

}  // namespace spheroshear::fuzz
