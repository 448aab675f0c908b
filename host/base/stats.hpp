// Steady-state statistics: means with standard errors from correlated series.
//
// Block averaging (Flyvbjerg & Petersen 1989): the series is repeatedly
// halved by averaging neighbouring pairs; the standard error is read where
// the estimate reaches its plateau. Functions of several means (the ensemble
// nematic order S2 = |<cos 2theta>, <sin 2theta>|) get errors by jackknife over
// blocks. docs/model.md states the method.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

namespace spheroshear {

struct MeanError {
  double mean = 0;
  double error = 0;          // standard error of the mean
  std::int64_t samples = 0;  // number of values used
  std::int64_t block_size = 1;  // samples per block where the plateau was read
  // Whether the block-size curve reached its plateau: some level with at
  // least 16 blocks passes the criterion of Lee, Needs & Drummond (2011),
  // B^3 > 2 n (error_B / error_1)^4. When false, the series is too short for
  // its correlation time and `error` is a lower bound.
  bool plateau = false;
  std::int64_t optimal_block = 0;  // the smallest such B; 0 when none
};

MeanError block_average(const std::vector<double>& series);

// Where a series' initial transient ends, by the MSER-5 rule (White 1997):
// the truncation d (a multiple of 5 samples, at most half the series) that
// minimises the squared standard error of the mean of the remaining batch
// means of 5, sum_(b >= d) (x_b - mean_d)^2 / (m - d)^2. A series that is
// still drifting puts its minimum at or near the half-way limit.
struct Truncation {
  std::int64_t samples = 0;  // samples to discard from the start
  bool settled = false;      // the minimum lies before the last tenth of the allowed range
};
Truncation mser_truncation(const std::vector<double>& series);

// f maps one mean per series (same length, aligned in time) to a value.
// The series are cut into `blocks` contiguous blocks (fewer if too short);
// returns f(full means) with the jackknife standard error over blocks.
MeanError jackknife(const std::vector<std::vector<double>>& series,
                    const std::function<double(const std::vector<double>&)>& f,
                    int blocks = 32);

}  // namespace spheroshear
