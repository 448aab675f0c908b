// Overdamped equations of motion and their Euler / Heun stages (seed eqs.
// for dr/dt and dtheta/dt, with k_d A_i = 1):
//   dr_i/dt     = shear_rate * y_i * xhat + F_i
//   dtheta_i/dt = -shear_rate * f(theta_i) + tau_i / I_i,
//   f(theta)    = (1 - (dI/I) cos 2theta) / 2,  cos 2theta = ux^2 - uy^2.
// Heun: k1 = v(S(t), gamma(t)); S* = S + dt k1; k2 = v(S*, gamma(t + dt));
//       S(t + dt) = S + dt (k1 + k2) / 2.
// Positions are wrapped into the box only at the end of a step; stage
// positions may sit slightly outside, which the minimum image handles, and
// the affine term uses the same image as the position, so LE stays consistent.
// Orientation: the unit vector u is rotated by the angle increment (no
// trigonometry of theta in the loop); theta is advanced by the same increment
// and kept in (-pi, pi]. The host resets u = (cos theta, sin theta) every 1024
// steps (host/engine/stepping.cpp), so the two never drift apart.
#pragma once

#include <cmath>
#include <limits>

#include "kernels/box.hpp"
#include "kernels/views.hpp"

namespace spheroshear {

SPH_DECLARE_TARGET

constexpr double kPi = 3.14159265358979323846;

// Rotates the unit vector (ux, uy) by phi, in straight-line code so that the
// particle loop vectorises (kernels/launch.hpp, Fused). Every normal step has
// |phi| < 0.1 and takes the Taylor series, exact to double precision there,
// instead of cos/sin. A larger angle (large torques or a large dt, rare) is
// reduced to (-pi, pi], divided by 32 (|a| <= pi/32 < 0.1) for the same
// series, and restored by five angle doublings: at most ~1e-14 rad from
// cos/sin (unit test RotateUnit). Both are computed and the result selected,
// so for |phi| < 0.1 the bits are the series' alone. One Newton step keeps
// |u| = 1 to rounding.
SPH_FN void rotate_unit(double& ux, double& uy, double phi) {
  const bool small = std::fabs(phi) < 0.1;
  const double turns = std::floor(phi * (1 / (2 * kPi)) + 0.5);
  const double a = small ? phi : (phi - turns * (2 * kPi)) * (1.0 / 32);
  // Multiplications by the reciprocals, not divisions: without -ffast-math
  // the compiler keeps each x / k as a division, 11 of them per particle.
  const double p2 = a * a;
  double s = a * (1 - p2 * (1.0 / 6) * (1 - p2 * (1.0 / 20) * (1 - p2 * (1.0 / 42) *
                                                         (1 - p2 * (1.0 / 72) * (1 - p2 * (1.0 / 110))))));
  double c = 1 - p2 * 0.5 * (1 - p2 * (1.0 / 12) * (1 - p2 * (1.0 / 30) * (1 - p2 * (1.0 / 56) *
                                                   (1 - p2 * (1.0 / 90) * (1 - p2 * (1.0 / 132))))));
  for (int k = 0; k < 5; ++k) {
    const double s2 = 2 * s * c, c2 = c * c - s * s;
    s = small ? s : s2;
    c = small ? c : c2;
  }
  const double nx = c * ux - s * uy;
  const double ny = s * ux + c * uy;
  const double g = 1.5 - 0.5 * (nx * nx + ny * ny);
  ux = nx * g;
  uy = ny * g;
}

SPH_FN double wrap_angle(double theta) {
  if (theta > kPi) theta -= 2 * kPi;
  if (theta <= -kPi) theta += 2 * kPi;
  return theta;
}

struct MotionParams {
  double shear_rate;
  double dI_over_I;     // (S_xx - S_yy) / (S_xx + S_yy), same for all particles
  double inv_inertia0;  // 1 / I when Mono
  double dt;
};

// Mutable state a stage writes.
struct StateView {
  double* x;
  double* y;
  double* ux;
  double* uy;
  double* theta;
};

// Velocity of particle i at (y, u) under forces (fx, fy, tau): the stages
// below and a sample's velocities (host/engine/engine_state.cpp, Engine::velocities).
template <class T>
SPH_FN void velocity(const MotionParams& mp, const double* inv_inertia, int i, double y, double ux,
                     double uy, double fx, double fy, double tau, double& vx, double& vy,
                     double& w) {
  vx = fx;
  vy = fy;
  if constexpr (T::sheared) vx += mp.shear_rate * y;
  w = 0;
  if constexpr (T::rods) {
    const double inv_i = T::mono ? mp.inv_inertia0 : inv_inertia[i];
    w = tau * inv_i;
    if constexpr (T::sheared) w -= mp.shear_rate * 0.5 * (1.0 - mp.dI_over_I * (ux * ux - uy * uy));
  }
}

// The end of a step: S(t + dt) = S(t) + (dx, dy, dtheta), positions wrapped
// into the box at the strain of t + dt, theta into (-pi, pi].
template <class T>
SPH_FN void advance(const StateView& s, const LeesEdwardsBox& box, int i, double dx, double dy,
                    double dtheta) {
  double xi = s.x[i] + dx;
  double yi = s.y[i] + dy;
  box.wrap<false>(xi, yi);
  s.x[i] = xi;
  s.y[i] = yi;
  if constexpr (T::rods) {
    double uxi = s.ux[i], uyi = s.uy[i];
    rotate_unit(uxi, uyi, dtheta);
    s.ux[i] = uxi;
    s.uy[i] = uyi;
    s.theta[i] = wrap_angle(s.theta[i] + dtheta);
  }
}

// The Heun predictor: S* = S + dt v(S). Stores k1 when asked.
template <class T>
struct PredictKernel {
  // Index i reads and writes only index i (the launchers vectorise it).
  static constexpr bool independent_lanes = true;
  MotionParams mp;
  const double* inv_inertia;
  const double* x;
  const double* y;
  const double* ux;
  const double* uy;
  const double* fx;
  const double* fy;
  const double* tau;
  StateView out;  // predicted state (may alias the input for Euler)
  double* k1x;    // nullptr: do not store k1
  double* k1y;
  double* k1w;

  SPH_FN void operator()(int i) const {
    double vx, vy, w;
    velocity<T>(mp, inv_inertia, i, y[i], ux[i], uy[i], fx[i], fy[i], T::rods ? tau[i] : 0.0, vx,
                vy, w);
    double uxi = ux[i], uyi = uy[i];
    const double xi = x[i], yi = y[i];
    if (k1x) {
      k1x[i] = vx;
      k1y[i] = vy;
      k1w[i] = w;
    }
    out.x[i] = xi + mp.dt * vx;
    out.y[i] = yi + mp.dt * vy;
    if constexpr (T::rods) {
      rotate_unit(uxi, uyi, mp.dt * w);
      out.ux[i] = uxi;
      out.uy[i] = uyi;
    }
  }
};

// Heun corrector: S(t+dt) = S + dt (k1 + k2) / 2 with k2 = v(S*), then wraps
// positions into the box at the strain of t + dt and theta into (-pi, pi].
template <class T>
struct CorrectKernel {
  // Index i reads and writes only index i (the launchers vectorise it).
  static constexpr bool independent_lanes = true;
  MotionParams mp;
  const double* inv_inertia;
  const double* xp;  // predicted state S*
  const double* yp;
  const double* uxp;
  const double* uyp;
  const double* fx;  // forces at S*
  const double* fy;
  const double* tau;
  const double* k1x;
  const double* k1y;
  const double* k1w;
  StateView s;  // S(t) in, S(t + dt) out
  LeesEdwardsBox box;
  // Adaptive Heun-Euler only (nullptr otherwise): the local error estimate
  // err_i = (dt/2) |(k2 - k1)_r, ext_i (k2 - k1)_theta|, the difference of
  // the Euler and Heun results, with ext_i = A_i + R_i the particle's outer
  // extent (the largest displacement of its surface per unit angle).
  double* err = nullptr;
  const double* radius = nullptr;
  const double* half_length = nullptr;

  SPH_FN void operator()(int i) const {
    double vx, vy, w;
    velocity<T>(mp, inv_inertia, i, yp[i], uxp[i], uyp[i], fx[i], fy[i], T::rods ? tau[i] : 0.0,
                vx, vy, w);
    const double h = 0.5 * mp.dt;
    if (err) {
      const double ex = vx - k1x[i], ey = vy - k1y[i];
      double e2 = ex * ex + ey * ey;
      if constexpr (T::rods) {
        const double ew = (radius[i] + half_length[i]) * (w - k1w[i]);
        e2 += ew * ew;
      }
      err[i] = h * std::sqrt(e2);
    }
    advance<T>(s, box, i, h * (k1x[i] + vx), h * (k1y[i] + vy), h * (k1w[i] + w));
  }
};

// Euler: the predictor written in place, then wrapped. theta needs the angle
// increment, so Euler has its own small kernel rather than reusing Predict.
template <class T>
struct EulerKernel {
  // Index i reads and writes only index i (the launchers vectorise it).
  static constexpr bool independent_lanes = true;
  MotionParams mp;
  const double* inv_inertia;
  const double* fx;
  const double* fy;
  const double* tau;
  StateView s;
  LeesEdwardsBox box;

  SPH_FN void operator()(int i) const {
    double vx, vy, w;
    velocity<T>(mp, inv_inertia, i, s.y[i], s.ux[i], s.uy[i], fx[i], fy[i],
                T::rods ? tau[i] : 0.0, vx, vy, w);
    advance<T>(s, box, i, mp.dt * vx, mp.dt * vy, mp.dt * w);
  }
};

// u = (cos theta, sin theta) from theta: the engine's periodic reset of the
// rotated unit vectors (host/engine/stepping.cpp, resync_orientation).
struct OrientationKernel {
  const double* theta;
  double* ux;
  double* uy;

  SPH_FN void operator()(int i) const {
    ux[i] = std::cos(theta[i]);
    uy[i] = std::sin(theta[i]);
  }
};

// The adaptive controller's max of the per-particle error estimates
// (CorrectKernel::err), a NaN counted as +inf so that the max sees it.
struct ErrorBoundKernel {
  const double* err;

  SPH_FN double operator()(int i) const {
    const double e = err[i];
    return e == e ? e : std::numeric_limits<double>::infinity();
  }
};

SPH_END_DECLARE_TARGET

}  // namespace spheroshear
