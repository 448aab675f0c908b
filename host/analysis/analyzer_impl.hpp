// The Analyzer's state and the parts of it that the analysis files share:
// the per-block sums, the rows kept per frame, and Analyzer::Impl, whose
// methods are spread over analysis.cpp (options, setup, accumulating a
// frame), pair_correlations.cpp (the pair pass), analysis_results.cpp
// (sums to tables) and analysis_state.cpp (save and restore). Internal to
// host/analysis.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include "host/analysis/analysis.hpp"

namespace spheroshear {
namespace analysis_detail {

constexpr double kPi = std::numbers::pi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kMaxBlocks = 64;
constexpr int kAxes = 4;

// Per-block sums. Every field is a flat vector; blocks merge by addition.
enum Field {
  kFrames,     // [0] frames in the block
  kOrient,     // [sum cos 2theta, sum sin 2theta, particles, sum theta', particles with theta']
  kThetaHist,  // P(theta) counts
  kDensCut,    // [direction][k] ordered-pair counts in the C_n cut bins
  kTilde,      // [k] ordered-pair counts with y_j - y_i in the bin at y_k (any x)
  kVySum, kS2Sum, kThSum,  // windowed cuts [direction][k]: sums of the pair products
  kWinCnt,     // [direction][k] ordered pairs in the window (shared by the three sums)
  kFlowSum, kFlowCnt,  // [strip] sum over frames of the strip mean v_x, frames with the strip occupied
  kFields
};

struct Block {
  std::vector<double> v[kFields];
  void add(const Block& o) {
    for (int f = 0; f < kFields; ++f)
      for (std::size_t k = 0; k < v[f].size(); ++k) v[f][k] += o.v[f][k];
  }
};

struct FlowWindow {
  std::int64_t frames = 0;
  std::vector<double> sum, cnt;
};

struct FrameRow {
  std::int64_t index;
  std::uint64_t step;
  double strain, s2, theta2;
};

struct FieldCell {
  float s2, theta2;
  std::uint16_t count;
};

}  // namespace analysis_detail

struct Analyzer::Impl {
  using Block = analysis_detail::Block;
  using FlowWindow = analysis_detail::FlowWindow;
  using FrameRow = analysis_detail::FrameRow;
  using FieldCell = analysis_detail::FieldCell;

  AnalysisOptions opt;
  AnalysisSystem sys;
  // What to compute.
  bool want_orient = false, want_flow = false, want_vy = false, want_dens = false, want_s2 = false,
       want_th = false, want_lengths = false, want_field = false;
  bool need_pairs = false;

  bool ready = false;
  std::size_t n = 0;
  double lx = 0, ly = 0, n0 = 0;
  double r_max = 0, reach = 0, h = 0, w = 0;
  int kcut = 0;    // cut samples 0..kcut at r_k = k h
  int kmap = 0;    // C_n map bins -kmap..kmap per direction
  int ktilde = 0;  // tilde C_n samples 0..ktilde
  int strips = 0;
  double strip = 0;
  std::string r_max_note;
  int ndir = 0;                     // directions of the cut fan
  double dphi = 0;                  // pi / ndir
  std::vector<double> dir_c, dir_s;  // cos, sin of phi_m (exact at 0 and pi/2)

  std::vector<Block> blocks;
  std::int64_t block_len = 1;
  std::vector<double> map;  // C_n map counts, not blocked (no errors on the map)
  std::int64_t frames_total = 0, frames_ensemble = 0;
  std::vector<FrameRow> rows;
  std::vector<FieldCell> field;  // grid^2 cells per frame, in frame order
  std::map<std::int64_t, FlowWindow> windows;

  Impl(AnalysisOptions o, AnalysisSystem s);
  Block new_block() const;
  void setup(std::size_t n_, double lx_, double ly_);
  Block& current_block();

  void add(const GsdFrame& f);
  void pairs(const GsdFrame& f, Block& b, const std::vector<double>* vel, const std::vector<double>* omega);
  void tilde(const GsdFrame& f, Block& b);
  AnalysisResults results() const;
  std::string save() const;
  void restore(const std::string& blob);

 private:
  struct Sums;
  void orientation_results(AnalysisResults& res, const Sums& s) const;
  void flow_results(AnalysisResults& res, const Sums& s) const;
  int director_direction(double& director) const;
  void cut_results(AnalysisResults& res, const Sums& s, const int (&axis_dir)[analysis_detail::kAxes]) const;
  void length_results(AnalysisResults& res) const;
  void field_results(AnalysisResults& res) const;
};

}  // namespace spheroshear
