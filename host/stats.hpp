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
};

MeanError block_average(const std::vector<double>& series);

// f maps one mean per series (same length, aligned in time) to a value.
// The series are cut into `blocks` contiguous blocks (fewer if too short);
// returns f(full means) with the jackknife standard error over blocks.
MeanError jackknife(const std::vector<std::vector<double>>& series,
                    const std::function<double(const std::vector<double>&)>& f,
                    int blocks = 32);

}  // namespace spheroshear
