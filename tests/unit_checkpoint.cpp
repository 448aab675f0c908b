// Checkpoint format, atomic writes and validation of damaged files.
//
// The round trips compare doubles by bit pattern, since a restart that is
// only "close" would break the bit-for-bit resume promise. The damage tests
// edit real files byte by byte; the ones that need a file that is damaged
// but still checksums correctly (a writer bug rather than a disk fault)
// re-seal it with a fresh CRC, so this file carries its own small parser of
// the layout documented at the top of host/io/checkpoint.cpp and thereby pins
// that layout. We run as root, so permission tricks cannot provoke write
// failures; blocked names and RLIMIT_FSIZE do instead.
#include "host/io/checkpoint.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>
#include <zlib.h>

#include <bit>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "host/base/errors.hpp"

namespace spheroshear {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<unsigned char>;

Checkpoint make_checkpoint(std::size_t n, std::uint64_t seed) {
  Checkpoint cp;
  cp.scene_toml = "[box]\nlx = 40.0\n# unicode \xc3\xa9 and an embedded NUL:\n";
  cp.scene_toml.push_back('\0');
  cp.scene_toml += "tail";
  cp.step = 123456789012345;
  cp.time = 0.1;
  cp.strain_total = -0.0;
  cp.strain_offset = std::numeric_limits<double>::denorm_min();
  cp.lx = 1.0 / 3.0;
  cp.ly = std::numeric_limits<double>::max();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  const double specials[] = {-0.0,
                             0.0,
                             0.1,
                             std::numeric_limits<double>::denorm_min(),
                             -std::numeric_limits<double>::denorm_min() * 12345,
                             std::numeric_limits<double>::min() / 3,
                             std::numeric_limits<double>::infinity(),
                             -std::numeric_limits<double>::infinity(),
                             std::bit_cast<double>(std::uint64_t{0x7ff80000deadbeefULL}),  // NaN with payload
                             std::nextafter(1.0, 2.0)};
  for (std::size_t i = 0; i < n; ++i) {
    const auto pick = [&](std::size_t k) { return (i + k) % 3 == 0 ? specials[(i + k) % std::size(specials)] : u(rng); };
    cp.x.push_back(pick(0));
    cp.y.push_back(pick(1));
    cp.theta.push_back(pick(2));
    const double t = u(rng) * 3.14159;
    cp.ux.push_back(std::cos(t));
    cp.uy.push_back(std::sin(t));
    cp.radius.push_back(0.5 + 0.1 * static_cast<double>(i % 2));
    cp.half_length.push_back(pick(3));
    cp.type_id.push_back(i % 5 == 0 ? std::numeric_limits<std::int32_t>::min() : static_cast<std::int32_t>(i % 2));
  }
  cp.crossing_events = -7;
  cp.neighbor_rebuilds = std::numeric_limits<std::int64_t>::max();
  cp.samples_written = std::numeric_limits<std::int64_t>::min();
  cp.frames_written = 42;
  return cp;
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}
bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

void expect_identical(const Checkpoint& a, const Checkpoint& b) {
  EXPECT_EQ(a.scene_toml, b.scene_toml);
  EXPECT_EQ(a.step, b.step);
  EXPECT_TRUE(same_bits(a.time, b.time));
  EXPECT_TRUE(same_bits(a.strain_total, b.strain_total));
  EXPECT_TRUE(same_bits(a.strain_offset, b.strain_offset));
  EXPECT_TRUE(same_bits(a.lx, b.lx));
  EXPECT_TRUE(same_bits(a.ly, b.ly));
  EXPECT_TRUE(same_bits(a.x, b.x));
  EXPECT_TRUE(same_bits(a.y, b.y));
  EXPECT_TRUE(same_bits(a.theta, b.theta));
  EXPECT_TRUE(same_bits(a.ux, b.ux));
  EXPECT_TRUE(same_bits(a.uy, b.uy));
  EXPECT_TRUE(same_bits(a.radius, b.radius));
  EXPECT_TRUE(same_bits(a.half_length, b.half_length));
  EXPECT_EQ(a.type_id, b.type_id);
  EXPECT_EQ(a.crossing_events, b.crossing_events);
  EXPECT_EQ(a.neighbor_rebuilds, b.neighbor_rebuilds);
  EXPECT_EQ(a.samples_written, b.samples_written);
  EXPECT_EQ(a.frames_written, b.frames_written);
}

Bytes slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), {});
}
void spit(const fs::path& p, const Bytes& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
  ASSERT_TRUE(out.good());
}

std::uint64_t le(const Bytes& b, std::size_t off, int n) {
  std::uint64_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = (v << 8) | b.at(off + static_cast<std::size_t>(i));
  return v;
}
void put_le(Bytes& b, std::size_t off, std::uint64_t v, int n) {
  for (int i = 0; i < n; ++i) b.at(off + static_cast<std::size_t>(i)) = static_cast<unsigned char>(v >> (8 * i));
}
void reseal(Bytes& b) {
  const auto crc = static_cast<std::uint32_t>(crc32(0L, b.data(), static_cast<uInt>(b.size() - 4)));
  put_le(b, b.size() - 4, crc, 4);
}

// Where one section sits in the file, by the documented layout.
struct SectionAt {
  std::size_t start, type_off, count_off, payload_off, end;
};
SectionAt find_section(const Bytes& b, const std::string& name) {
  std::size_t off = 12;
  while (off < b.size() - 4) {
    SectionAt s{};
    s.start = off;
    const std::size_t len = le(b, off, 4);
    const std::string got(b.begin() + static_cast<std::ptrdiff_t>(off + 4),
                          b.begin() + static_cast<std::ptrdiff_t>(off + 4 + len));
    s.type_off = off + 4 + len;
    s.count_off = s.type_off + 4;
    s.payload_off = s.count_off + 8;
    const std::uint64_t type = le(b, s.type_off, 4);
    const std::size_t es = type == 1 ? 1 : type == 2 ? 4 : 8;
    s.end = s.payload_off + es * le(b, s.count_off, 8);
    if (got == name) return s;
    off = s.end;
  }
  ADD_FAILURE() << "no section " << name;
  return {};
}

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("spheroshear_ck_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name = "state.ck") const { return (dir_ / name).string(); }

  // Runs read_checkpoint and returns the InputError message ("" if none).
  static std::string input_error(const std::string& p) {
    try {
      read_checkpoint(p);
    } catch (const InputError& e) {
      return e.what();
    } catch (const std::exception& e) {
      return std::string("wrong exception type: ") + e.what();
    }
    return "";
  }

  fs::path dir_;
};

TEST_F(CheckpointTest, RoundTripIsBitwiseExact) {
  for (std::size_t n : {0u, 1u, 1000u}) {
    SCOPED_TRACE(n);
    const Checkpoint cp = make_checkpoint(n, 17 + n);
    write_checkpoint(path(), cp);
    expect_identical(cp, read_checkpoint(path()));
    EXPECT_FALSE(fs::exists(path() + ".tmp"));
  }
}

TEST_F(CheckpointTest, DefaultCheckpointRoundTrips) {
  write_checkpoint(path(), Checkpoint{});
  expect_identical(Checkpoint{}, read_checkpoint(path()));
}

TEST_F(CheckpointTest, FileStartsWithMagicAndVersionAndEndsWithCrc) {
  write_checkpoint(path(), make_checkpoint(3, 1));
  const Bytes b = slurp(path());
  ASSERT_GT(b.size(), 16u);
  EXPECT_EQ(std::string(b.begin(), b.begin() + 8), "SPHSHCK1");
  EXPECT_EQ(le(b, 8, 4), 1u);
  EXPECT_EQ(le(b, b.size() - 4, 4), crc32(0L, b.data(), static_cast<uInt>(b.size() - 4)));
  // Little-endian float64 bit patterns, whatever the host.
  const SectionAt t = find_section(b, "time");
  EXPECT_EQ(le(b, t.type_off, 4), 4u);
  EXPECT_EQ(le(b, t.count_off, 8), 1u);
  EXPECT_EQ(le(b, t.payload_off, 8), std::bit_cast<std::uint64_t>(0.1));
}

TEST_F(CheckpointTest, OverwriteReplacesOldContent) {
  write_checkpoint(path(), make_checkpoint(1000, 1));
  const Checkpoint small = make_checkpoint(2, 2);
  write_checkpoint(path(), small);
  expect_identical(small, read_checkpoint(path()));
}

TEST_F(CheckpointTest, PathWithoutDirectoryWritesInCwd) {
  const fs::path old = fs::current_path();
  fs::current_path(dir_);
  const Checkpoint cp = make_checkpoint(4, 3);
  EXPECT_NO_THROW(write_checkpoint("bare.ck", cp));
  fs::current_path(old);
  expect_identical(cp, read_checkpoint(path("bare.ck")));
}

TEST_F(CheckpointTest, TruncatedFilesAreRejected) {
  write_checkpoint(path(), make_checkpoint(50, 4));
  const Bytes full = slurp(path());
  const std::size_t cuts[] = {0, 1, 7, 8, 11, 12, 13, 15, 16, 40, full.size() / 2, full.size() - 5,
                              full.size() - 4, full.size() - 1};
  for (std::size_t len : cuts) {
    SCOPED_TRACE(len);
    spit(path("cut.ck"), Bytes(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(len)));
    const std::string msg = input_error(path("cut.ck"));
    EXPECT_NE(msg, "");
    EXPECT_NE(msg.find(path("cut.ck")), std::string::npos) << msg;
  }
}

TEST_F(CheckpointTest, TruncationBeforeTrailerReportsChecksum) {
  write_checkpoint(path(), make_checkpoint(50, 4));
  Bytes b = slurp(path());
  b.resize(b.size() / 2);
  spit(path(), b);
  EXPECT_NE(input_error(path()).find("checksum mismatch, the file is corrupt or truncated"), std::string::npos);
}

TEST_F(CheckpointTest, EveryFlippedByteIsDetected) {
  write_checkpoint(path(), make_checkpoint(3, 5));
  const Bytes good = slurp(path());
  for (std::size_t i = 0; i < good.size(); ++i) {
    Bytes bad = good;
    bad[i] ^= 0x10;
    spit(path("bad.ck"), bad);
    const std::string msg = input_error(path("bad.ck"));
    ASSERT_NE(msg, "") << "flip at byte " << i << " went unnoticed";
    ASSERT_EQ(msg.find("wrong exception"), std::string::npos) << msg;
  }
}

TEST_F(CheckpointTest, WrongMagicIsRejected) {
  write_checkpoint(path(), make_checkpoint(3, 6));
  Bytes b = slurp(path());
  b[7] = '2';
  reseal(b);
  spit(path(), b);
  const std::string msg = input_error(path());
  EXPECT_NE(msg.find("magic"), std::string::npos) << msg;
  EXPECT_NE(msg.find(path()), std::string::npos) << msg;

  spit(path("text.ck"), Bytes{'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd', '\n', 0, 0, 0, 0, 0, 0});
  EXPECT_NE(input_error(path("text.ck")).find("magic"), std::string::npos);
}

TEST_F(CheckpointTest, UnsupportedVersionNamesBothVersions) {
  write_checkpoint(path(), make_checkpoint(3, 7));
  Bytes b = slurp(path());
  put_le(b, 8, 7, 4);
  reseal(b);
  spit(path(), b);
  const std::string msg = input_error(path());
  EXPECT_NE(msg.find("version 7"), std::string::npos) << msg;
  EXPECT_NE(msg.find("version 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find(path()), std::string::npos) << msg;
}

TEST_F(CheckpointTest, MissingFileIsIoError) {
  try {
    read_checkpoint(path("nope.ck"));
    FAIL() << "no exception";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find(path("nope.ck")), std::string::npos) << e.what();
  }
}

TEST_F(CheckpointTest, ReadingADirectoryIsIoError) { EXPECT_THROW(read_checkpoint(dir_.string()), IoError); }

TEST_F(CheckpointTest, UnknownSectionsAreIgnored) {
  const Checkpoint cp = make_checkpoint(5, 8);
  write_checkpoint(path(), cp);
  Bytes b = slurp(path());
  // A float64[2] section "future_field" inserted mid-file and an int32[0]
  // one appended, as a newer writer might.
  Bytes extra;
  const auto add = [&](const std::string& name, std::uint32_t type, std::uint64_t count, std::size_t payload) {
    const std::size_t o = extra.size();
    extra.resize(o + 4 + name.size() + 12 + payload, 0xab);
    put_le(extra, o, name.size(), 4);
    std::memcpy(extra.data() + o + 4, name.data(), name.size());
    put_le(extra, o + 4 + name.size(), type, 4);
    put_le(extra, o + 8 + name.size(), count, 8);
  };
  add("future_field", 4, 2, 16);
  const SectionAt x = find_section(b, "x");
  b.insert(b.begin() + static_cast<std::ptrdiff_t>(x.start), extra.begin(), extra.end());
  extra.clear();
  add("z", 2, 0, 0);
  b.insert(b.end() - 4, extra.begin(), extra.end());
  reseal(b);
  spit(path(), b);
  expect_identical(cp, read_checkpoint(path()));
}

TEST_F(CheckpointTest, MissingSectionIsNamed) {
  write_checkpoint(path(), make_checkpoint(5, 9));
  Bytes b = slurp(path());
  const SectionAt t = find_section(b, "theta");
  b.erase(b.begin() + static_cast<std::ptrdiff_t>(t.start), b.begin() + static_cast<std::ptrdiff_t>(t.end));
  reseal(b);
  spit(path(), b);
  const std::string msg = input_error(path());
  EXPECT_NE(msg.find("'theta'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing"), std::string::npos) << msg;
}

TEST_F(CheckpointTest, PerParticleArrayWithWrongLengthIsNamed) {
  write_checkpoint(path(), make_checkpoint(5, 10));
  Bytes b = slurp(path());
  const SectionAt t = find_section(b, "half_length");
  put_le(b, t.count_off, 6, 8);
  b.insert(b.begin() + static_cast<std::ptrdiff_t>(t.end), 8, 0);
  reseal(b);
  spit(path(), b);
  const std::string msg = input_error(path());
  EXPECT_NE(msg.find("'half_length'"), std::string::npos) << msg;
  EXPECT_NE(msg.find(path()), std::string::npos) << msg;
}

TEST_F(CheckpointTest, HugeCountDoesNotReadPastTheEnd) {
  write_checkpoint(path(), make_checkpoint(5, 11));
  for (std::uint64_t count : {std::uint64_t{6}, std::uint64_t{1} << 61, ~std::uint64_t{0}}) {
    SCOPED_TRACE(count);
    Bytes b = slurp(path());
    put_le(b, find_section(b, "type_id").count_off, count, 8);
    reseal(b);
    spit(path("huge.ck"), b);
    EXPECT_NE(input_error(path("huge.ck")), "");
  }
  // Text has no expected length, so only the bounds check stands between a
  // bad count and a read past the buffer.
  for (std::uint64_t count : {std::uint64_t{1} << 40, std::uint64_t{100000}}) {
    SCOPED_TRACE(count);
    Bytes t = slurp(path());
    put_le(t, find_section(t, "scene_toml").count_off, count, 8);
    reseal(t);
    spit(path("huge.ck"), t);
    EXPECT_NE(input_error(path("huge.ck")).find("'scene_toml' claims"), std::string::npos);
  }
  // The last section's count pushes it one element past the trailer.
  Bytes b = slurp(path());
  put_le(b, find_section(b, "analysis_state").count_off, 2, 8);
  reseal(b);
  spit(path("huge.ck"), b);
  EXPECT_NE(input_error(path("huge.ck")).find("analysis_state"), std::string::npos);
}

TEST_F(CheckpointTest, WrongTypeAndNegativeCountAreNamed) {
  write_checkpoint(path(), make_checkpoint(5, 12));
  Bytes b = slurp(path());
  put_le(b, find_section(b, "step").type_off, 4, 4);  // int64 -> float64, same size
  reseal(b);
  spit(path(), b);
  EXPECT_NE(input_error(path()).find("'step'"), std::string::npos);

  write_checkpoint(path(), make_checkpoint(0, 12));
  b = slurp(path());
  put_le(b, find_section(b, "n_particles").payload_off, ~std::uint64_t{0}, 8);  // -1
  reseal(b);
  spit(path(), b);
  EXPECT_NE(input_error(path()).find("'n_particles'"), std::string::npos);
}

TEST_F(CheckpointTest, DuplicateSectionIsRejected) {
  write_checkpoint(path(), make_checkpoint(2, 13));
  Bytes b = slurp(path());
  const SectionAt t = find_section(b, "time");
  const Bytes copy(b.begin() + static_cast<std::ptrdiff_t>(t.start), b.begin() + static_cast<std::ptrdiff_t>(t.end));
  b.insert(b.end() - 4, copy.begin(), copy.end());
  reseal(b);
  spit(path(), b);
  EXPECT_NE(input_error(path()).find("'time'"), std::string::npos);
}

TEST_F(CheckpointTest, GarbageSectionHeaderIsRejected) {
  write_checkpoint(path(), make_checkpoint(2, 14));
  Bytes b = slurp(path());
  b.insert(b.end() - 4, {0x03, 0x00, 0x00});  // a name length cut short
  reseal(b);
  spit(path(), b);
  EXPECT_NE(input_error(path()).find("truncated"), std::string::npos);

  b = slurp(path());
  put_le(b, 12, 100000, 4);  // absurd name length of the first section
  reseal(b);
  spit(path(), b);
  EXPECT_NE(input_error(path()), "");
}

TEST_F(CheckpointTest, InconsistentCheckpointIsRefusedBeforeWriting) {
  Checkpoint cp = make_checkpoint(3, 15);
  cp.uy.pop_back();
  EXPECT_THROW(write_checkpoint(path(), cp), std::invalid_argument);
  EXPECT_FALSE(fs::exists(path()));
  EXPECT_FALSE(fs::exists(path() + ".tmp"));
}

TEST_F(CheckpointTest, MissingDirectoryIsIoErrorWithoutLeftovers) {
  const std::string p = (dir_ / "no" / "such" / "dir" / "state.ck").string();
  try {
    write_checkpoint(p, make_checkpoint(3, 16));
    FAIL() << "no exception";
  } catch (const IoError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(p), std::string::npos) << msg;
    EXPECT_NE(msg.find(std::strerror(ENOENT)), std::string::npos) << msg;
  }
  EXPECT_FALSE(fs::exists(p + ".tmp"));
  EXPECT_FALSE(fs::exists(dir_ / "no"));
}

TEST_F(CheckpointTest, BlockedTemporaryNameKeepsOldCheckpoint) {
  const Checkpoint old = make_checkpoint(10, 17);
  write_checkpoint(path(), old);
  // A directory squatting on the temporary name makes open() fail.
  fs::create_directory(path() + ".tmp");
  std::ofstream(path() + ".tmp/keep") << "x";
  EXPECT_THROW(write_checkpoint(path(), make_checkpoint(20, 18)), IoError);
  expect_identical(old, read_checkpoint(path()));
  EXPECT_TRUE(fs::exists(path() + ".tmp/keep"));  // not ours, not touched
}

TEST_F(CheckpointTest, FailedRenameRemovesTemporaryFile) {
  // rename() of a file over a non-empty directory fails after the data has
  // been written and synced: the cleanup path must remove the .tmp.
  fs::create_directory(path());
  std::ofstream(path() + "/keep") << "x";
  try {
    write_checkpoint(path(), make_checkpoint(10, 19));
    FAIL() << "no exception";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("rename"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(path() + ".tmp"));
  EXPECT_TRUE(fs::exists(path() + "/keep"));
}

TEST_F(CheckpointTest, ShortWriteKeepsOldCheckpoint) {
  // RLIMIT_FSIZE makes write() stop partway and then fail with EFBIG, the
  // same path as a full disk, even for root.
  const Checkpoint old = make_checkpoint(10, 20);
  write_checkpoint(path(), old);
  const Checkpoint big = make_checkpoint(100000, 21);  // ~6 MB

  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit lim = saved;
  lim.rlim_cur = 1 << 20;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &lim), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  std::string msg;
  try {
    write_checkpoint(path(), big);
  } catch (const IoError& e) {
    msg = e.what();
  }
  std::signal(SIGXFSZ, old_handler);
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &saved), 0);

  EXPECT_NE(msg.find(std::strerror(EFBIG)), std::string::npos) << msg;
  EXPECT_NE(msg.find(path()), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(path() + ".tmp"));
  expect_identical(old, read_checkpoint(path()));
  // And the big one goes through once the limit is lifted.
  write_checkpoint(path(), big);
  expect_identical(big, read_checkpoint(path()));
}

// ------------------------------------------------ previous checkpoint and fallback

// A checkpoint that validate_checkpoint accepts (make_checkpoint's extreme
// values are for the format, not for an engine state).
Checkpoint valid_checkpoint(std::size_t n, std::int64_t step) {
  Checkpoint cp;
  cp.scene_toml = "[system]\nn = " + std::to_string(n) + "\n";
  cp.step = step;
  cp.time = 0.02 * static_cast<double>(step);
  cp.lx = 10;
  cp.ly = 12;
  for (std::size_t i = 0; i < n; ++i) {
    cp.x.push_back(0.5 + static_cast<double>(i));
    cp.y.push_back(1.5);
    cp.theta.push_back(0.1 * static_cast<double>(i));
    cp.ux.push_back(std::cos(cp.theta.back()));
    cp.uy.push_back(std::sin(cp.theta.back()));
    cp.radius.push_back(0.5);
    cp.half_length.push_back(2);
    cp.type_id.push_back(0);
  }
  return cp;
}

TEST_F(CheckpointTest, KeepPreviousHoldsTheOneBefore) {
  const std::string prev = previous_checkpoint_path(path("checkpoint.bin"));
  EXPECT_EQ(prev, path("checkpoint.prev.bin"));
  EXPECT_EQ(previous_checkpoint_path("checkpoint.bin"), "checkpoint.prev.bin");
  write_checkpoint(path("checkpoint.bin"), valid_checkpoint(3, 100), true);
  EXPECT_FALSE(fs::exists(prev));  // nothing before the first
  write_checkpoint(path("checkpoint.bin"), valid_checkpoint(3, 200), true);
  write_checkpoint(path("checkpoint.bin"), valid_checkpoint(3, 300), true);
  EXPECT_EQ(read_checkpoint(path("checkpoint.bin")).step, 300);
  EXPECT_EQ(read_checkpoint(prev).step, 200);
  EXPECT_FALSE(fs::exists(prev + ".tmp"));
  EXPECT_FALSE(fs::exists(path("checkpoint.bin") + ".tmp"));
  // Without keep_previous the previous one is left alone.
  write_checkpoint(path("checkpoint.bin"), valid_checkpoint(3, 400));
  EXPECT_EQ(read_checkpoint(prev).step, 200);
}

TEST_F(CheckpointTest, CorruptNewestFallsBackToPrevious) {
  const std::string ck = path("checkpoint.bin");
  write_checkpoint(ck, valid_checkpoint(4, 10), true);
  write_checkpoint(ck, valid_checkpoint(4, 20), true);
  const CheckpointChoice good = read_checkpoint_or_previous(ck);
  EXPECT_EQ(good.checkpoint.step, 20);
  EXPECT_EQ(good.path, ck);
  EXPECT_TRUE(good.problem.empty());

  Bytes b = slurp(ck);
  b[b.size() / 2] ^= 0x01;  // one flipped bit anywhere
  spit(ck, b);
  const CheckpointChoice fb = read_checkpoint_or_previous(ck);
  EXPECT_EQ(fb.checkpoint.step, 10);
  EXPECT_EQ(fb.path, previous_checkpoint_path(ck));
  EXPECT_NE(fb.problem.find("checksum"), std::string::npos) << fb.problem;
  EXPECT_NE(fb.problem.find(ck), std::string::npos) << fb.problem;

  // Torn: cut short, as a filesystem that ignored fsync could leave it.
  b = slurp(previous_checkpoint_path(ck));
  spit(ck, Bytes(b.begin(), b.begin() + static_cast<std::ptrdiff_t>(b.size() / 3)));
  EXPECT_EQ(read_checkpoint_or_previous(ck).checkpoint.step, 10);
  // Missing (the moment between two renames without hard links).
  fs::remove(ck);
  EXPECT_EQ(read_checkpoint_or_previous(ck).checkpoint.step, 10);
}

TEST_F(CheckpointTest, BothUnusableNamesBoth) {
  const std::string ck = path("checkpoint.bin");
  write_checkpoint(ck, valid_checkpoint(4, 10), true);
  write_checkpoint(ck, valid_checkpoint(4, 20), true);
  for (const std::string& p : {ck, previous_checkpoint_path(ck)}) {
    Bytes b = slurp(p);
    b[20] ^= 0xff;
    spit(p, b);
  }
  try {
    read_checkpoint_or_previous(ck);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(ck), std::string::npos) << m;
    EXPECT_NE(m.find(previous_checkpoint_path(ck)), std::string::npos) << m;
  }
  fs::remove(previous_checkpoint_path(ck));
  try {
    read_checkpoint_or_previous(ck);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no previous checkpoint"), std::string::npos) << e.what();
  }
}

TEST_F(CheckpointTest, ValuesNoEngineStateHoldsAreNamed) {
  const std::string ck = path("checkpoint.bin");
  auto message = [&](const Checkpoint& cp) {
    try {
      validate_checkpoint(cp, ck);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message(valid_checkpoint(5, 7)), "");
  Checkpoint cp = valid_checkpoint(5, 7);
  cp.y[3] = std::nan("");
  EXPECT_NE(message(cp).find("section 'y' entry 3"), std::string::npos) << message(cp);
  cp = valid_checkpoint(5, 7);
  cp.theta[4] = std::numeric_limits<double>::infinity();
  EXPECT_NE(message(cp).find("'theta' entry 4"), std::string::npos) << message(cp);
  cp = valid_checkpoint(5, 7);
  cp.radius[0] = 0;
  EXPECT_NE(message(cp).find("'radius' entry 0"), std::string::npos) << message(cp);
  cp = valid_checkpoint(5, 7);
  cp.lx = -1;
  EXPECT_NE(message(cp).find("'lx'"), std::string::npos) << message(cp);
  cp = valid_checkpoint(5, 7);
  cp.step = -3;
  EXPECT_NE(message(cp).find("'step' is negative"), std::string::npos) << message(cp);
  cp = valid_checkpoint(5, 7);
  cp.samples_written = -1;
  EXPECT_NE(message(cp).find("samples_written"), std::string::npos) << message(cp);
  EXPECT_NE(message(cp).find(ck), std::string::npos) << message(cp);

  // A NaN that checksums fine is refused at resume and the previous one used.
  write_checkpoint(ck, valid_checkpoint(5, 7), true);
  cp = valid_checkpoint(5, 8);
  cp.x[2] = std::nan("");
  write_checkpoint(ck, cp, true);
  const CheckpointChoice c = read_checkpoint_or_previous(ck);
  EXPECT_EQ(c.checkpoint.step, 7);
  EXPECT_NE(c.problem.find("'x' entry 2"), std::string::npos) << c.problem;
}

}  // namespace
}  // namespace spheroshear
