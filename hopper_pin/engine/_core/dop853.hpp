// The integrator both engines of the core use: a DOP853 that follows scipy.integrate.solve_ivp
// step for step (tables, initial step, error norm, step control, dense output) and scipy's brentq
// for the events' location on the dense output.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

#include "dop853_tables.hpp"

namespace hopper {

using Eigen::MatrixXd;
using Eigen::VectorXd;
constexpr double EPS = std::numeric_limits<double>::epsilon();
constexpr double INF = std::numeric_limits<double>::infinity();

inline double rms(const VectorXd& v) { return v.norm() / std::sqrt((double)v.size()); }

// scipy.optimize.brentq (scipy/optimize/Zeros/brentq.c) with xtol = rtol = 4 eps.
template <class F>
double brentq(F&& f, double xa, double xb) {
  const double xtol = 4 * EPS, rtol = 4 * EPS;
  double xpre = xa, xcur = xb, xblk = 0.0, fblk = 0.0, spre = 0.0, scur = 0.0;
  double fpre = f(xpre), fcur = f(xcur);
  if (fpre == 0) return xpre;
  if (fcur == 0) return xcur;
  for (int i = 0; i < 100; ++i) {
    if (fpre != 0 && fcur != 0 && (std::signbit(fpre) != std::signbit(fcur))) {
      xblk = xpre;
      fblk = fpre;
      spre = scur = xcur - xpre;
    }
    if (std::fabs(fblk) < std::fabs(fcur)) {
      xpre = xcur;
      xcur = xblk;
      xblk = xpre;
      fpre = fcur;
      fcur = fblk;
      fblk = fpre;
    }
    const double delta = (xtol + rtol * std::fabs(xcur)) / 2;
    const double sbis = (xblk - xcur) / 2;
    if (fcur == 0 || std::fabs(sbis) < delta) return xcur;
    if (std::fabs(spre) > delta && std::fabs(fcur) < std::fabs(fpre)) {
      double stry;
      if (xpre == xblk) {
        stry = -fcur * (xcur - xpre) / (fcur - fpre);
      } else {
        const double dpre = (fpre - fcur) / (xpre - xcur);
        const double dblk = (fblk - fcur) / (xblk - xcur);
        stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
      }
      if (2 * std::fabs(stry) < std::min(std::fabs(spre), 3 * std::fabs(sbis) - delta)) {
        spre = scur;
        scur = stry;
      } else {
        spre = sbis;
        scur = sbis;
      }
    } else {
      spre = sbis;
      scur = sbis;
    }
    xpre = xcur;
    fpre = fcur;
    if (std::fabs(scur) > delta)
      xcur += scur;
    else
      xcur += (sbis > 0 ? delta : -delta);
    fcur = f(xcur);
  }
  return xcur;
}

// The integrator's arithmetic is written out in loops over preallocated storage, in the order
// of the Eigen expressions it replaced (each stage's sum in stage order, then times h), so that
// no step allocates; Fun is the right-hand side, fun(t, y, dy) with dy sized already.
template <class Fun>
class Dop853 {
 public:
  Dop853(Fun& fun, double t0, const VectorXd& y0, double t_bound, double rtol, double atol)
      : fun_(fun), t(t0), y(y0), t_bound_(t_bound), rtol_(std::max(rtol, 100 * EPS)), atol_(atol) {
    n_ = (int)y0.size();
    K_.resize(n_, dop853::N_STAGES_EXTENDED);
    F_.resize(n_, dop853::INTERPOLATOR_POWER);
    for (VectorXd* v : {&y_old, &f, &stage_, &dk_, &y_new_, &scale_, &e5_, &e3_, &dense_y_old_}) v->resize(n_);
    fun_(t, y, f);
    h_abs_ = initial_step();
  }

  // OdeSolver.step: false when the step failed (step size too small).
  bool step() {
    if (t == t_bound_) {
      t_old = t;
      t = t_bound_;
      finished = true;
      return true;
    }
    const double t_start = t;
    if (!step_impl()) return false;
    t_old = t_start;
    if (t - t_bound_ >= 0) finished = true;
    return true;
  }

  // Dop853DenseOutput between t_old and t (three more right-hand side evaluations).
  void dense_output() {
    const double h = h_previous_;
    for (int s = dop853::N_STAGES + 1; s < dop853::N_STAGES_EXTENDED; ++s) {
      stage_of(s, h, y_old);
      fun_(t_old + dop853::C[s] * h, stage_, dk_);
      K_.col(s) = dk_;
    }
    for (int i = 0; i < n_; ++i) {
      const double f_old = K_(i, 0), delta_y = y[i] - y_old[i];
      F_(i, 0) = delta_y;
      F_(i, 1) = h * f_old - delta_y;
      F_(i, 2) = 2 * delta_y - h * (f[i] + f_old);
    }
    for (int r = 0; r < dop853::INTERPOLATOR_POWER - 3; ++r) {
      double* acc = &F_(0, 3 + r);
      for (int i = 0; i < n_; ++i) acc[i] = 0.0;
      for (int j = 0; j < dop853::N_STAGES_EXTENDED; ++j) {
        const double d = dop853::D[r][j];
        const double* k = &K_(0, j);
        for (int i = 0; i < n_; ++i) acc[i] += d * k[i];
      }
      for (int i = 0; i < n_; ++i) acc[i] *= h;
    }
    dense_t_old_ = t_old;
    dense_h_ = t - t_old;
    dense_y_old_ = y_old;
  }

  // The dense output at tt.
  VectorXd sol(double tt) const {
    const double x = (tt - dense_t_old_) / dense_h_;
    VectorXd out(n_);
    for (int i = 0; i < n_; ++i) {
      double v = 0.0;
      for (int r = 0; r < dop853::INTERPOLATOR_POWER; ++r) {
        v += F_(i, dop853::INTERPOLATOR_POWER - 1 - r);
        v *= r % 2 == 0 ? x : 1 - x;
      }
      out[i] = v + dense_y_old_[i];
    }
    return out;
  }

  double t, t_old = 0.0;
  VectorXd y, y_old, f;
  bool finished = false;

  // The last dense output's F (7 rows of size n, stacked into one vector row by row).
  VectorXd dense_F() const {
    VectorXd out(dop853::INTERPOLATOR_POWER * n_);
    for (int i = 0; i < dop853::INTERPOLATOR_POWER; ++i) out.segment(i * n_, n_) = F_.col(i);
    return out;
  }

 private:
  // out = sum_j K_j c[j] (j < count), each entry's sum in stage order; unrolled for the sizes of
  // planar hoppers' states (2 to 8 joints)
  void combine(const double* c, int count, VectorXd& out) const {
    switch (n_) {
      case 4: return combine_n<4>(c, count, out.data());
      case 6: return combine_n<6>(c, count, out.data());
      case 8: return combine_n<8>(c, count, out.data());
      case 10: return combine_n<10>(c, count, out.data());
      case 12: return combine_n<12>(c, count, out.data());
      case 14: return combine_n<14>(c, count, out.data());
      case 16: return combine_n<16>(c, count, out.data());
      default: break;
    }
    double* o = out.data();
    for (int i = 0; i < n_; ++i) o[i] = 0.0;
    for (int j = 0; j < count; ++j) {
      const double cj = c[j];
      const double* k = &K_(0, j);
      for (int i = 0; i < n_; ++i) o[i] += k[i] * cj;
    }
  }

  template <int N>
  void combine_n(const double* c, int count, double* o) const {
    double acc[N];
    for (int i = 0; i < N; ++i) acc[i] = 0.0;
    const double* k = K_.data();
    for (int j = 0; j < count; ++j, k += N) {
      const double cj = c[j];
      for (int i = 0; i < N; ++i) acc[i] += k[i] * cj;
    }
    for (int i = 0; i < N; ++i) o[i] = acc[i];
  }

  // stage_ = base + h * sum_j A[s][j] K_j (j < s)
  void stage_of(int s, double h, const VectorXd& base) {
    combine(dop853::A[s], s, dk_);
    for (int i = 0; i < n_; ++i) stage_[i] = base[i] + dk_[i] * h;
  }

  double initial_step() {
    const double interval = std::abs(t_bound_ - t);
    if (interval == 0.0) return 0.0;
    const VectorXd scale = atol_ + y.array().abs() * rtol_;
    const double d0 = rms(y.cwiseQuotient(scale)), d1 = rms(f.cwiseQuotient(scale));
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min(h0, interval);
    const VectorXd y1 = y + h0 * f;
    VectorXd f1(n_);
    fun_(t + h0, y1, f1);
    const double d2 = rms((f1 - f).cwiseQuotient(scale)) / h0;
    double h1;
    if (d1 <= 1e-15 && d2 <= 1e-15)
      h1 = std::max(1e-6, h0 * 1e-3);
    else
      h1 = std::pow(0.01 / std::max(d1, d2), 1.0 / 8.0);
    return std::min({100 * h0, h1, interval});
  }

  bool step_impl() {
    const double min_step = 10 * std::abs(std::nextafter(t, INF) - t);
    double h_abs = h_abs_ < min_step ? min_step : h_abs_;
    bool accepted = false, rejected = false;
    double h = 0.0, t_new = t;
    while (!accepted) {
      if (h_abs < min_step) return false;
      h = h_abs;
      t_new = t + h;
      if (t_new - t_bound_ > 0) t_new = t_bound_;
      h = t_new - t;
      h_abs = std::abs(h);
      // rk_step
      K_.col(0) = f;
      for (int s = 1; s < dop853::N_STAGES; ++s) {
        stage_of(s, h, y);
        fun_(t + dop853::C[s] * h, stage_, dk_);
        K_.col(s) = dk_;
      }
      combine(dop853::B, dop853::N_STAGES, dk_);
      for (int i = 0; i < n_; ++i) y_new_[i] = y[i] + h * dk_[i];
      fun_(t + h, y_new_, dk_);
      K_.col(dop853::N_STAGES) = dk_;
      for (int i = 0; i < n_; ++i) scale_[i] = atol_ + std::max(std::abs(y[i]), std::abs(y_new_[i])) * rtol_;
      const double error_norm = error_norm_of(h);
      if (error_norm < 1) {
        double factor = error_norm == 0 ? 10.0 : std::min(10.0, 0.9 * std::pow(error_norm, -0.125));
        if (rejected) factor = std::min(1.0, factor);
        h_abs *= factor;
        accepted = true;
      } else {
        h_abs *= std::max(0.2, 0.9 * std::pow(error_norm, -0.125));
        rejected = true;
      }
    }
    h_previous_ = h;
    y_old.swap(y);
    t = t_new;
    y = y_new_;
    h_abs_ = h_abs;
    f = K_.col(dop853::N_STAGES);
    return true;
  }

  double error_norm_of(double h) {
    combine(dop853::E5, dop853::N_STAGES + 1, e5_);
    combine(dop853::E3, dop853::N_STAGES + 1, e3_);
    for (int i = 0; i < n_; ++i) {
      e5_[i] /= scale_[i];
      e3_[i] /= scale_[i];
    }
    const double r5 = e5_.norm(), r3 = e3_.norm();
    const double n5 = r5 * r5, n3 = r3 * r3;
    if (n5 == 0 && n3 == 0) return 0.0;
    const double denom = n5 + 0.01 * n3;
    return std::abs(h) * n5 / std::sqrt(denom * n_);
  }

  Fun& fun_;
  double t_bound_, rtol_, atol_, h_abs_ = 0.0, h_previous_ = 0.0;
  int n_ = 0;
  MatrixXd K_;  // the stages, one per column
  MatrixXd F_;  // the dense output's rows, one per column
  VectorXd stage_, dk_, y_new_, scale_, e5_, e3_;
  double dense_t_old_ = 0.0, dense_h_ = 1.0;
  VectorXd dense_y_old_;
};

template <class V>
bool all_finite(const V& y) {
  return y.allFinite();
}

}  // namespace hopper
