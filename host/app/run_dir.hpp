// The run directory's files when a run starts or resumes (host/app/run.cpp):
// each throws InputError (exit 2) naming the file when it does not hold what
// the checkpoint recorded, IoError (exit 4) when it cannot be replaced.
#pragma once

#include <cstdint>
#include <filesystem>

#include "host/io/checkpoint.hpp"

namespace spheroshear {

// Keeps the header and the first `rows` data rows of a CSV file.
void truncate_csv(const std::filesystem::path& path, std::int64_t rows);
// Keeps the first `frames` frames of a GSD file.
void truncate_gsd(const std::filesystem::path& path, std::int64_t frames);
// Whether the run in `dir` ended normally at the step of `cp` and the total strain.
bool finished_with(const std::filesystem::path& dir, const Checkpoint& cp, double total_strain);
// Refuses a directory that holds a run, unless force.
void check_out_dir(const std::filesystem::path& dir, bool force);

}  // namespace spheroshear
