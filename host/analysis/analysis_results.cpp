// From the accumulated sums to the tables and summary.json: the value of
// each ensemble quantity from the sums of all blocks, its error from the
// jackknife over the blocks (host/base/stats.hpp), one helper per observable.
// The summary's keys come out in the order the helpers add them, which is
// the order of summary.json.
#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <tuple>

#include "host/analysis/analyzer_impl.hpp"
#include "host/base/stats.hpp"

namespace spheroshear {

using namespace analysis_detail;

namespace {

const char* const kAxisNames[kAxes] = {"x", "y", "x_prime", "y_prime"};

Table::Column num_col(std::string name, std::vector<double> v) {
  Table::Column c;
  c.name = std::move(name);
  c.num = std::move(v);
  return c;
}
Table::Column text_col(std::string name, std::vector<std::string> v) {
  Table::Column c;
  c.name = std::move(name);
  c.text = std::move(v);
  c.is_text = true;
  return c;
}

nlohmann::ordered_json finite_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}
nlohmann::ordered_json entry(const MeanError& m) {
  nlohmann::ordered_json j;
  j["mean"] = finite_or_null(m.mean);
  j["error"] = finite_or_null(m.error);
  return j;
}

}  // namespace

// Block sums as series over blocks, their totals, and the jackknife of a
// function of several series.
struct Analyzer::Impl::Sums {
  const std::vector<Block>& blocks;
  std::size_t nb;

  std::vector<double> series(Field fd, std::size_t idx) const {
    std::vector<double> s(nb);
    for (std::size_t k = 0; k < nb; ++k) s[k] = blocks[k].v[fd][idx];
    return s;
  }
  double total(Field fd, std::size_t idx) const {
    double s = 0;
    for (const Block& bl : blocks) s += bl.v[fd][idx];
    return s;
  }
  MeanError jk(std::vector<std::vector<double>> s, const std::function<double(const std::vector<double>&)>& f) const {
    return jackknife(s, f, static_cast<int>(std::max<std::size_t>(nb, 1)));
  }
};

AnalysisResults Analyzer::Impl::results() const {
  AnalysisResults res;
  nlohmann::ordered_json& sum = res.summary;
  sum["frames"] = frames_total;
  sum["frames_ensemble"] = frames_ensemble;
  sum["from_strain"] = opt.from_strain;
  sum["shear_rate"] = sys.shear_rate;
  if (ready) {
    sum["box"] = {{"Lx", lx}, {"Ly", ly}, {"N", n}, {"n0", n0}};
    sum["r_max"] = r_max;
    if (!r_max_note.empty()) sum["r_max_note"] = r_max_note;
  }
  sum["bin_width"] = opt.bin_width;
  sum["window"] = opt.window;
  // The helpers below look "observables" up again each time: a reference
  // into an ordered_json object dangles once a later key reallocates it.
  sum["observables"];
  nlohmann::ordered_json& skipped = sum["skipped"];
  skipped = nlohmann::ordered_json::object();
  if (!sys.rods)
    for (const char* s : {"orientation", "nematic_correlation", "angular_velocity_correlation", "nematic_field"})
      skipped[s] = "disks (alpha = 0) have no orientation";
  if (!ready) return res;

  const Sums sums{blocks, blocks.size()};
  if (sums.nb == 0) {
    sum["note"] = "no frame at or after from_strain: no ensemble averages";
  }
  orientation_results(res, sums);
  // Flow profile: windows of strain, then the ensemble ("all").
  flow_results(res, sums);
  if (sums.nb == 0) return res;

  double director = 0;
  const int dir_x = director_direction(director);
  const int axis_dir[kAxes] = {0, ndir / 2, dir_x, (dir_x + ndir / 2) % ndir};
  cut_results(res, sums, axis_dir);
  if (need_pairs) {
    const double axis_angle = dir_x * dphi > 0.5 * kPi ? dir_x * dphi - kPi : dir_x * dphi;
    sum["director"] = {{"mode", opt.director ? "fixed" : "ensemble theta2 of the frames used"},
                       {"theta2_rad", director},
                       {"x_prime_angle_rad", axis_angle},
                       {"angle_step_rad", dphi},
                       {"directions", ndir}};
  }
  length_results(res);
  field_results(res);
  sum["blocks"] = sums.nb;
  sum["frames_per_block"] = block_len;
  return res;
}

void Analyzer::Impl::orientation_results(AnalysisResults& res, const Sums& sums) const {
  if (!want_orient) return;
  const double rate = sys.shear_rate;
  Table per;
  std::vector<double> fi, st, ss, s2v, t2v;
  for (const FrameRow& r : rows) {
    fi.push_back(static_cast<double>(r.index));
    st.push_back(static_cast<double>(r.step));
    ss.push_back(r.strain);
    s2v.push_back(r.s2);
    t2v.push_back(r.theta2);
  }
  per.columns = {num_col("frame", fi), num_col("step", st), num_col("strain", ss), num_col("S2", s2v),
                 num_col("theta2_rad", t2v)};
  res.tables["orientation_frames"] = std::move(per);
  if (sums.nb > 0) {
    const auto c = sums.series(kOrient, 0), s = sums.series(kOrient, 1), p = sums.series(kOrient, 2);
    nlohmann::ordered_json o;
    o["S2"] = entry(sums.jk({c, s, p}, [](const std::vector<double>& m) { return std::hypot(m[0], m[1]) / m[2]; }));
    o["theta2_rad"] =
        entry(sums.jk({c, s, p}, [](const std::vector<double>& m) { return 0.5 * std::atan2(m[1], m[0]); }));
    std::vector<double> inst;
    for (const FrameRow& r : rows)
      if (r.strain + 1e-9 >= opt.from_strain) inst.push_back(r.s2);
    o["S2_instantaneous_mean"] = entry(block_average(inst));
    const auto ts = sums.series(kOrient, 3), tn = sums.series(kOrient, 4);
    if (rate > 0 && std::accumulate(tn.begin(), tn.end(), 0.0) > 0)
      o["omega_over_rate"] =
            entry(sums.jk({ts, tn}, [rate](const std::vector<double>& m) { return m[0] / m[1] / rate; }));
    res.summary["observables"]["orientation"] = o;
    Table pt;
    const double dtheta = kPi / opt.theta_bins;
    std::vector<double> th, thd, pv, pe;
    for (int k = 0; k < opt.theta_bins; ++k) {
      const double centre = -0.5 * kPi + (k + 0.5) * dtheta;
      th.push_back(centre);
      thd.push_back(centre * 180 / kPi);
      const MeanError m =
          sums.jk({sums.series(kThetaHist, k), p},
                  [dtheta](const std::vector<double>& v) { return v[0] / v[1] / dtheta; });
      pv.push_back(m.mean);
      pe.push_back(m.error);
    }
    pt.columns = {num_col("theta_rad", th), num_col("theta_deg", thd), num_col("P_per_rad", pv),
                  num_col("P_per_rad_err", pe)};
    res.tables["orientation_distribution"] = std::move(pt);
  }
}

void Analyzer::Impl::flow_results(AnalysisResults& res, const Sums& sums) const {
  if (!want_flow) return;
  const double rate = sys.shear_rate;
  Table t;
  std::vector<std::string> label;
  std::vector<double> g0, g1, fr, yc, v, ve, aff;
  const double scale = rate > 0 ? 1.0 / rate : 1.0;
  auto add_rows = [&](const std::string& lab, double a, double bnd, double frames, const std::vector<double>& val,
                      const std::vector<double>& err) {
    for (int s = 0; s < strips; ++s) {
      const double y = (s + 0.5) * strip;
      label.push_back(lab);
      g0.push_back(a);
      g1.push_back(bnd);
      fr.push_back(frames);
      yc.push_back(y);
      v.push_back(val[s] * scale);
      ve.push_back(err[s] * scale);
      aff.push_back(rate > 0 ? y : rate * y);
    }
  };
  for (const auto& [k, win] : windows) {
    std::vector<double> val(strips), err(strips, kNaN);
    for (int s = 0; s < strips; ++s) val[s] = win.cnt[s] > 0 ? win.sum[s] / win.cnt[s] : kNaN;
    add_rows("window", k * opt.strain_window, (k + 1) * opt.strain_window, static_cast<double>(win.frames), val,
             err);
  }
  double max_dev = 0;
  if (sums.nb > 0) {
    std::vector<double> val(strips), err(strips);
    for (int s = 0; s < strips; ++s) {
      const MeanError m = sums.jk({sums.series(kFlowSum, s), sums.series(kFlowCnt, s)},
                                  [](const std::vector<double>& x) { return x[0] / x[1]; });
      val[s] = m.mean;
      err[s] = m.error;
      if (rate > 0 && std::isfinite(m.mean)) max_dev = std::max(max_dev, std::abs(m.mean / rate - (s + 0.5) * strip));
    }
    add_rows("all", opt.from_strain, rows.empty() ? kNaN : rows.back().strain, static_cast<double>(frames_ensemble),
             val, err);
  }
  t.columns = {text_col("window", label), num_col("gamma0", g0), num_col("gamma1", g1), num_col("frames", fr),
               num_col("y_over_2Rs", yc), num_col(rate > 0 ? "vx_over_rate" : "vx", v),
               num_col(rate > 0 ? "vx_over_rate_err" : "vx_err", ve),
               num_col(rate > 0 ? "affine_vx_over_rate" : "affine_vx", aff)};
  res.tables["flow_profile"] = std::move(t);
  res.summary["observables"]["flow_profile"] = {{"strip_width", strip},
                         {"strips", strips},
                         {"strain_window", opt.strain_window},
                         {"affine_profile", "v_x = shear_rate * y, y in [0, Ly) (host flow frame)"},
                         {"max_abs_deviation_over_rate_all", max_dev}};
}

// The director: the ensemble theta2 from the summed cos 2theta, sin 2theta
// of all blocks (or the fixed one), rounded to the nearest direction of the
// fan, whose index is returned; y' is the direction pi/2 further on.
int Analyzer::Impl::director_direction(double& director_out) const {
  double theta2_ens = 0;
  {
    double cs = 0, ss = 0;
    for (const Block& bl : blocks) {
      cs += bl.v[kOrient][0];
      ss += bl.v[kOrient][1];
    }
    theta2_ens = 0.5 * std::atan2(ss, cs);
  }
  const double director = opt.director ? *opt.director : theta2_ens;
  int dir_x = 0;
  {
    const double u = director - kPi * std::floor(director / kPi);  // [0, pi]
    dir_x = static_cast<int>(std::lround(u / dphi)) % ndir;
    if (dir_x < 0) dir_x += ndir;
  }
  director_out = director;
  return dir_x;
}

// Cuts: one table per observable, rows (axis, r); cell(d, k) and
// pairs_of(d, k) take the direction d of the fan.
void Analyzer::Impl::cut_results(AnalysisResults& res, const Sums& sums, const int (&axis_dir)[kAxes]) const {
  const double nn = static_cast<double>(n);
  const double rate = sys.shear_rate;
  const int stride = kcut + 1;
  auto cut_table = [&](const std::string& value, const std::function<MeanError(int d, int k)>& cell,
                       const std::function<double(int d, int k)>& pairs_of) {
    Table t;
    std::vector<std::string> ax;
    std::vector<double> r, c, e, np;
    for (int a = 0; a < kAxes; ++a)
      for (int k = 0; k <= kcut; ++k) {
        const MeanError m = cell(axis_dir[a], k);
        ax.push_back(kAxisNames[a]);
        r.push_back(k * h);
        c.push_back(m.mean);
        e.push_back(m.error);
        np.push_back(pairs_of(axis_dir[a], k));
      }
    t.columns = {text_col("axis", ax), num_col("r_over_2Rs", r), num_col(value, c), num_col(value + "_err", e),
                 num_col("pairs", np)};
    return t;
  };
  const auto frames_series = sums.series(kFrames, 0);
  const double frames_used = sums.total(kFrames, 0);

  if (want_dens) {
    const double norm = nn * n0 * h * h;
    res.tables["density_correlation_cuts"] = cut_table(
        "C_n",
        [&](int a, int k) {
          return sums.jk({sums.series(kDensCut, a * stride + k), frames_series},
                         [norm](const std::vector<double>& m) { return m[0] / m[1] / norm - 1; });
        },
        [&](int a, int k) { return sums.total(kDensCut, a * stride + k); });
    Table mt;
    std::vector<double> mx, my, mc;
    const int mside = 2 * kmap + 1;
    for (int iy = -kmap; iy <= kmap; ++iy)
      for (int ix = -kmap; ix <= kmap; ++ix) {
        mx.push_back(ix * h);
        my.push_back(iy * h);
        mc.push_back(map[static_cast<std::size_t>(iy + kmap) * mside + (ix + kmap)] / frames_used / norm - 1);
      }
    mt.columns = {num_col("x_over_2Rs", mx), num_col("y_over_2Rs", my), num_col("C_n", mc)};
    res.tables["density_correlation_map"] = std::move(mt);
    Table tt;
    std::vector<double> ty, tc, te;
    const double lxn0 = lx * n0;
    for (int k = 0; k <= ktilde; ++k) {
      const MeanError m = sums.jk({sums.series(kTilde, k), frames_series}, [&](const std::vector<double>& v) {
        return v[0] / v[1] / (nn * h) - lxn0;
      });
      ty.push_back(k * h);
      tc.push_back(m.mean);
      te.push_back(m.error);
    }
    tt.columns = {num_col("y_over_2Rs", ty), num_col("Ct_n", tc), num_col("Ct_n_err", te)};
    res.tables["density_transverse"] = std::move(tt);
  }
  if (want_vy)
    res.tables["velocity_correlation"] = cut_table(
        "C_vy",
        [&](int a, int k) {
          return sums.jk({sums.series(kVySum, a * stride + k), sums.series(kWinCnt, a * stride + k)},
                         [](const std::vector<double>& m) { return m[0] / m[1]; });
        },
        [&](int a, int k) { return sums.total(kWinCnt, a * stride + k); });
  if (want_s2) {
    const auto c = sums.series(kOrient, 0), s = sums.series(kOrient, 1), p = sums.series(kOrient, 2);
    res.tables["nematic_correlation"] = cut_table(
        "C_S2",
        [&](int a, int k) {
          return sums.jk({sums.series(kS2Sum, a * stride + k), sums.series(kWinCnt, a * stride + k), c, s, p},
                         [](const std::vector<double>& m) {
                           const double cc = m[2] / m[4], ss = m[3] / m[4];
                           return m[0] / m[1] - (cc * cc + ss * ss);
                         });
        },
        [&](int a, int k) { return sums.total(kWinCnt, a * stride + k); });
  }
  if (want_th) {
    const auto ts = sums.series(kOrient, 3), tn = sums.series(kOrient, 4);
    const double r2 = rate > 0 ? rate * rate : 1.0;
    res.tables["angular_velocity_correlation"] = cut_table(
        "C_thetaprime",
        [&](int a, int k) {
          return sums.jk({sums.series(kThSum, a * stride + k), sums.series(kWinCnt, a * stride + k), ts, tn},
                         [r2](const std::vector<double>& m) {
                           const double mean = m[2] / m[3];
                           return (m[0] / m[1] - mean * mean) / r2;
                         });
        },
        [&](int a, int k) { return sums.total(kWinCnt, a * stride + k); });
  }
}

// Correlation lengths of C_n and C_S2: peak envelopes where the cut
// oscillates, the cut itself where it decays monotonically. The windowed
// C_S2 samples are fitted one window apart, so that their errors are
// independent; the C_n bins do not overlap.
void Analyzer::Impl::length_results(AnalysisResults& res) const {
  if (!want_lengths) return;
  Table lt, pk;
  std::vector<std::string> lo, la, lm, ln, po, pa, pm;
  std::vector<double> xi, xe, am, ae, chi, np, nf, nm, rf, rl, pr, pc, pe;
  const int hood = std::max(1, static_cast<int>(std::lround(0.5 / h)));
  for (const auto& [name, value, rmin, spacing] : {std::tuple<std::string, std::string, double, double>{
                                                       "density_correlation_cuts", "C_n", h, h},
                                                   {"nematic_correlation", "C_S2", 0.5 * w, std::max(h, w)}}) {
    auto it = res.tables.find(name);
    if (it == res.tables.end()) continue;
    const Table& t = it->second;
    for (int a = 0; a < kAxes; ++a) {
      std::vector<double> r, c, e;
      for (std::size_t row = 0; row < t.rows(); ++row)
        if (t.col("axis").text[row] == kAxisNames[a]) {
          r.push_back(t.col("r_over_2Rs").num[row]);
          c.push_back(t.col(value).num[row]);
          e.push_back(t.col(value + "_err").num[row]);
        }
      const CorrelationLength len = fit_correlation_length(r, c, e, rmin, hood, spacing);
      const ExpFit& fit = len.fit;
      for (std::size_t p : len.points) {
        po.push_back(value);
        pa.push_back(kAxisNames[a]);
        pm.push_back(len.method);
        pr.push_back(r[p]);
        pc.push_back(c[p]);
        pe.push_back(e[p]);
      }
      lo.push_back(value);
      la.push_back(kAxisNames[a]);
      lm.push_back(len.method);
      xi.push_back(fit.ok ? fit.xi : kNaN);
      xe.push_back(fit.ok ? fit.xi_err : kNaN);
      am.push_back(fit.ok ? fit.amplitude : kNaN);
      ae.push_back(fit.ok ? fit.amplitude_err : kNaN);
      chi.push_back(fit.ok ? fit.chi2_red : kNaN);
      np.push_back(len.method == "peaks" ? static_cast<double>(len.points.size()) : 0.0);
      nf.push_back(static_cast<double>(len.points.size()));
      nm.push_back(len.minima);
      rf.push_back(len.r_first);
      rl.push_back(len.r_last);
      ln.push_back(fit.ok ? "" : fit.note);
      nlohmann::ordered_json j;
      j["method"] = len.method;
      j["xi_over_2Rs"] = finite_or_null(fit.ok ? fit.xi : kNaN);
      j["xi_err"] = finite_or_null(fit.ok ? fit.xi_err : kNaN);
      j["peaks"] = len.method == "peaks" ? len.points.size() : 0;
      j["points"] = len.points.size();
      j["r_first_over_2Rs"] = finite_or_null(len.r_first);
      j["r_last_over_2Rs"] = finite_or_null(len.r_last);
      if (!fit.ok) j["note"] = fit.note;
      res.summary["observables"]["correlation_lengths"][value][kAxisNames[a]] = j;
    }
  }
  lt.columns = {text_col("observable", lo),      text_col("axis", la),         text_col("method", lm),
                num_col("xi_over_2Rs", xi),      num_col("xi_err", xe),        num_col("amplitude", am),
                num_col("amplitude_err", ae),    num_col("chi2_red", chi),     num_col("peaks", np),
                num_col("points", nf),           num_col("minima", nm),        num_col("r_first_over_2Rs", rf),
                num_col("r_last_over_2Rs", rl),  text_col("note", ln)};
  pk.columns = {text_col("observable", po), text_col("axis", pa), text_col("method", pm),
                num_col("r_over_2Rs", pr),  num_col("C", pc),     num_col("C_err", pe)};
  res.tables["correlation_lengths"] = std::move(lt);
  res.tables["correlation_length_peaks"] = std::move(pk);
  // Only asked for the lengths: the cuts they came from stay in memory only.
  auto wanted = [&](const char* s) {
    return opt.what.empty() || std::find(opt.what.begin(), opt.what.end(), s) != opt.what.end();
  };
  if (!wanted("density_correlation"))
    for (const char* s : {"density_correlation_cuts", "density_correlation_map", "density_transverse"})
      res.tables.erase(s);
  if (!wanted("nematic_correlation")) res.tables.erase("nematic_correlation");
}

void Analyzer::Impl::field_results(AnalysisResults& res) const {
  if (!want_field) return;
  Table t;
  const int g = opt.grid;
  std::vector<double> fi, fs, ci, cj, cx, cy, cn, s2v, t2v;
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (int c = 0; c < g * g; ++c) {
      const FieldCell& fc = field[r * g * g + c];
      fi.push_back(static_cast<double>(rows[r].index));
      fs.push_back(rows[r].strain);
      ci.push_back(c % g);
      cj.push_back(c / g);
      cx.push_back((c % g + 0.5) * lx / g);
      cy.push_back((c / g + 0.5) * ly / g);
      cn.push_back(fc.count);
      s2v.push_back(fc.s2);
      t2v.push_back(fc.theta2);
    }
  t.columns = {num_col("frame", fi),       num_col("strain", fs),     num_col("i", ci),
               num_col("j", cj),           num_col("x_over_2Rs", cx), num_col("y_over_2Rs", cy),
               num_col("particles", cn),   num_col("S2", s2v),        num_col("theta2_rad", t2v)};
  res.tables["nematic_field"] = std::move(t);
}

}  // namespace spheroshear
