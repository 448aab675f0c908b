// Fuzz target: the checkpoint reader (host/io/checkpoint.cpp).
//
// read_checkpoint() takes a path, so each input is written to a scratch file
// (fuzz_support.hpp). A CRC-32 guards the payload, which random mutations
// almost never satisfy; each input is therefore read twice, as given and
// with its last four bytes replaced by the correct checksum, so the fuzzer
// also explores the section decoder behind the check. An accepted checkpoint
// goes where `spheroshear resume` sends it: its embedded scene is parsed,
// and it must write and read back unchanged.
#include <zlib.h>

#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "host/io/checkpoint.hpp"
#include "host/scene/scene.hpp"
#include "tests/fuzz/fuzz_support.hpp"

using namespace spheroshear;

namespace {

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}
bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

bool same(const Checkpoint& a, const Checkpoint& b) {
  return a.scene_toml == b.scene_toml && a.step == b.step && same_bits(a.time, b.time) &&
         same_bits(a.strain_total, b.strain_total) && same_bits(a.strain_offset, b.strain_offset) &&
         same_bits(a.lx, b.lx) && same_bits(a.ly, b.ly) && same_bits(a.x, b.x) && same_bits(a.y, b.y) &&
         same_bits(a.theta, b.theta) && same_bits(a.ux, b.ux) && same_bits(a.uy, b.uy) &&
         same_bits(a.radius, b.radius) && same_bits(a.half_length, b.half_length) &&
         same_bits(a.type_id, b.type_id) && a.crossing_events == b.crossing_events &&
         a.neighbor_rebuilds == b.neighbor_rebuilds && a.samples_written == b.samples_written &&
         a.frames_written == b.frames_written && a.ref_valid == b.ref_valid &&
         a.ref_pending == b.ref_pending && a.ref_step == b.ref_step && same_bits(a.ref_x, b.ref_x) &&
         same_bits(a.ref_y, b.ref_y) && same_bits(a.ref_ux, b.ref_ux) && same_bits(a.ref_uy, b.ref_uy) &&
         a.analysis_state == b.analysis_state;
}

void one(const std::string& path, const std::string& copy) {
  Checkpoint cp;
  if (!fuzz::guarded("read_checkpoint", [&] { cp = read_checkpoint(path); })) return;
  fuzz::guarded("parse_scene of the embedded scene",
                [&] { (void)parse_scene(cp.scene_toml, path + " (embedded scene)"); });
  try {
    write_checkpoint(copy, cp);
  } catch (const std::exception& e) {
    fuzz::bug(std::string("a checkpoint that was read cannot be written: ") + e.what());
  }
  Checkpoint back;
  try {
    back = read_checkpoint(copy);
  } catch (const std::exception& e) {
    fuzz::bug(std::string("a rewritten checkpoint cannot be read: ") + e.what());
  }
  if (!same(cp, back)) fuzz::bug("a checkpoint changes when written and read again");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static fuzz::ScratchFiles scratch{{fuzz::scratch_path("checkpoint.bin"), fuzz::scratch_path("checkpoint-copy.bin")}};
  const std::string& path = scratch.paths[0];
  fuzz::write_bytes(path, data, size);
  one(path, scratch.paths[1]);
  if (size >= 16) {
    std::vector<std::uint8_t> fixed(data, data + size);
    const std::size_t body = size - 4;
    const auto crc = static_cast<std::uint32_t>(crc32(crc32(0L, Z_NULL, 0), fixed.data(), static_cast<uInt>(body)));
    for (int i = 0; i < 4; ++i) fixed[body + i] = static_cast<std::uint8_t>(crc >> (8 * i));
    if (std::memcmp(fixed.data() + body, data + body, 4) != 0) {
      fuzz::write_bytes(path, fixed.data(), fixed.size());
      one(path, scratch.paths[1]);
    }
  }
  return 0;
}
