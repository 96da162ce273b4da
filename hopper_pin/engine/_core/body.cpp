// The compiled engine of a body with several feet (hopper_pin/hybrid/strides.py): one contact
// mode integrated to the first of its guards, by the DOP853 and the event location that follow
// scipy.integrate.solve_ivp step for step (dop853.hpp). The stride's walk from mode to mode (which
// guards a mode has, which feet an impact pins and releases, the holds at its events) stays on
// the Python side, which hands each mode's guards over as codes and calls the core's impact,
// contact forces and energy at the events; the flow is the Python path's
// (hopper_pin/dynamics/contacts.py): the KKT system of the mode's free coordinates and stance
// feet, the held coordinates' accelerations by the mode's (linear) hold.
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/serialization/model.hpp>

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include "body.hpp"
#include "dop853.hpp"
#include "small_lu.hpp"
#include "springs.hpp"

namespace nb = nanobind;

namespace hopper::body {

// What a guard measures (strides.py's guards, each as value = sign * (measure - offset), crossed
// going down): a stance foot's normal force, a foot centre's height above the ground, how far the
// stance feet's foremost contact point is ahead of a foot's, the base's vertical rate, the base
// ahead of a foot's contact point, the base's height, a hip's height, a leg's length.
enum GuardKind {
  NORMAL_FORCE = 0,
  HEIGHT = 1,
  LEAD = 2,
  APEX = 3,
  MIDSTANCE = 4,
  BASE = 5,
  HIP = 6,
  LEG = 7
};
// How an integration ended: a guard hit, the time bound, the step size too small, too many
// right-hand sides, a singular KKT system.
enum End { HIT = 0, TIMEOUT = 1, FAILED = 2, WORK_LIMIT = 3, SINGULAR = 4 };

constexpr int X = 0, Z = 1;

// A singular KKT system at a finite state (dependent contacts), and a mode or a variational
// integration over its budget of right-hand sides; runtime errors where they reach Python.
struct Singular : std::runtime_error {
  Singular() : std::runtime_error("body core: the contacts' KKT system is singular") {}
};
struct WorkLimit : std::runtime_error {
  WorkLimit() : std::runtime_error("body core: more right-hand side evaluations than allowed") {}
};
constexpr int SIGNAL_STEPS = 64;  // steps between checks for Ctrl-C

void check_signals(long step) {
  if (step % SIGNAL_STEPS == 0 && PyErr_CheckSignals() != 0) throw nb::python_error();
}

struct ModeData {
  std::vector<int> feet;  // stance feet in the body's order
  std::vector<int> free;  // coordinates not held
  MatrixXd hold;          // ContactDynamics.hold_rates as a matrix (n x n)
};

struct Guard {
  int kind;
  int foot;  // the foot (or, for HIP, the hip's coordinate)
  double offset;
  double sign;
};

struct ModeOut {
  int end = HIT;
  int guard = -1;
  double t = 0.0;
  VectorXd y;
  long calls = 0;
  std::vector<double> ts, step_t_old, step_t;
  std::vector<VectorXd> step_y_old, step_F;
};

class BodyCore {
 public:
  BodyCore(const std::string& model_text, std::vector<int> centre, std::vector<int> contact,
           std::vector<double> radius, std::vector<int> hip, const std::vector<int>& spring_index,
           const std::vector<int>& spring_law, const std::vector<double>& spring_k,
           const std::vector<double>& spring_rest)
      : centre_(std::move(centre)), contact_(std::move(contact)), radius_(std::move(radius)), hip_(std::move(hip)) {
    model_.loadFromString(model_text);
    data_ = pinocchio::Data(model_);
    kin_ = pinocchio::Data(model_);
    deriv_ = pinocchio::Data(model_);
    n_ = model_.nv;
    const size_t feet = centre_.size();
    if (contact_.size() != feet || radius_.size() != feet || hip_.size() != feet)
      throw std::invalid_argument("body core: one centre, contact, radius and hip per foot");
    for (size_t i = 0; i < spring_index.size(); ++i)
      springs_.push_back(Spring{spring_index[i], spring_law[i], spring_k[i], spring_rest[i]});
    J6_.resize(6, n_);
  }

  int nv() const { return n_; }

  void check_guard(int kind, int index) const {
    const int feet = (int)centre_.size();
    const bool foot = kind == HEIGHT || kind == LEAD || kind == MIDSTANCE || kind == LEG || kind == NORMAL_FORCE;
    if (kind < NORMAL_FORCE || kind > LEG || (foot && (index < 0 || index >= feet)) ||
        (kind == HIP && (index < 0 || index >= n_)) || (kind == LEG && hip_[index] < 0))
      throw std::invalid_argument("body core: a guard's kind or index is out of range");
  }

  void check_state(const VectorXd& y) const {
    if (y.size() != 2 * n_) throw std::invalid_argument("body core: a state has 2 nv entries");
  }

  void set_mode(int mask, std::vector<int> feet, std::vector<int> free, const MatrixXd& hold) {
    if (hold.rows() != n_ || hold.cols() != n_) throw std::invalid_argument("body core: hold matrix is n x n");
    modes_[mask] = ModeData{std::move(feet), std::move(free), hold};
  }

  bool has_mode(int mask) const { return modes_.count(mask) > 0; }

  // qdd (n) and the stance feet's forces (2k) in the mode at y; Singular where the KKT system is.
  void solve(const VectorXd& y, int mask, VectorXd& qdd, VectorXd& lam) {
    const ModeData& md = mode(mask);
    const auto q = y.head(n_), v = y.tail(n_);
    // crba in the WORLD convention leaves the placements and joint Jacobians in data, and the
    // RNEA of nonLinearEffects the joints' velocities and their accelerations at qdd = 0 with
    // gravity (a_gf): a stance foot's joint's without gravity is a_gf + oMi^-1 g (core.cpp's
    // stance, two passes fewer than forwardKinematics and computeJointJacobians).
    pinocchio::crba(model_, data_, q, pinocchio::Convention::WORLD);
    data_.M.triangularView<Eigen::StrictlyLower>() = data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    const VectorXd& h = pinocchio::nonLinearEffects(model_, data_, q, v);
    const int k = (int)md.feet.size(), c = (int)md.free.size();
    for (int f = 0; f < k; ++f) {
      const pinocchio::JointIndex joint = model_.frames[contact_[md.feet[f]]].parentJoint;
      data_.a[joint] = data_.a_gf[joint] + data_.oMi[joint].actInv(pinocchio::Motion(model_.gravity));
    }
    tau_.setZero(n_);
    for (const Spring& s : springs_) tau_[s.index] = s.force(q[s.index]);
    K_.setZero(c + 2 * k, c + 2 * k);
    rhs_.resize(c + 2 * k);
    for (int i = 0; i < c; ++i) {
      for (int j = 0; j < c; ++j) K_(i, j) = data_.M(md.free[i], md.free[j]);
      rhs_[i] = tau_[md.free[i]] - h[md.free[i]];
    }
    for (int f = 0; f < k; ++f) {
      const int frame = contact_[md.feet[f]];
      J6_.setZero();
      pinocchio::getFrameJacobian(model_, data_, frame, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
      const auto acc = pinocchio::getFrameClassicalAcceleration(model_, data_, frame, pinocchio::LOCAL_WORLD_ALIGNED);
      for (int r = 0; r < 2; ++r) {
        const int row = c + 2 * f + r, axis = 2 * r;
        for (int j = 0; j < c; ++j) {
          K_(row, j) = J6_(axis, md.free[j]);
          K_(j, row) = J6_(axis, md.free[j]);
        }
        rhs_[row] = -acc.linear()[axis];
      }
    }
    lu_.compute(K_);
    lu_.solve_in_place(rhs_);
    // a non-finite state gives non-finite rates, and the integrator's step control fails on
    // them as scipy's does (integration_failed); only a finite state's singular system is one
    if (!rhs_.allFinite() && y.allFinite()) throw Singular{};
    raw_.setZero(n_);
    for (int i = 0; i < c; ++i) raw_[md.free[i]] = rhs_[i];
    qdd = md.hold * raw_;
    lam = -rhs_.tail(2 * k);
  }

  // The inelastic impact that pins the mode's feet (contacts.py's impact): the free rates v+ and
  // the impulses L from [M J'; J 0] [v+; -L] = [M v; 0] on the free coordinates, the held rates by
  // the mode's hold. False (and nothing set) where the feet's Jacobian on the free coordinates has
  // a singular value below dependent times its largest; Singular where the system is.
  bool impact(const VectorXd& y, int mask, double dependent, VectorXd& y_plus, VectorXd& impulse) {
    const ModeData& md = mode(mask);
    const auto q = y.head(n_), v = y.tail(n_);
    pinocchio::crba(model_, data_, q, pinocchio::Convention::WORLD);
    data_.M.triangularView<Eigen::StrictlyLower>() = data_.M.transpose().triangularView<Eigen::StrictlyLower>();
    const int k = (int)md.feet.size(), c = (int)md.free.size();
    MatrixXd Jc(2 * k, c);
    for (int f = 0; f < k; ++f) {
      J6_.setZero();
      pinocchio::getFrameJacobian(model_, data_, contact_[md.feet[f]], pinocchio::LOCAL_WORLD_ALIGNED, J6_);
      for (int r = 0; r < 2; ++r)
        for (int j = 0; j < c; ++j) Jc(2 * f + r, j) = J6_(2 * r, md.free[j]);
    }
    if (k > 0 && c > 0) {
      const VectorXd sv = Eigen::JacobiSVD<MatrixXd>(Jc).singularValues();
      if (!(sv[sv.size() - 1] > dependent * sv[0])) return false;
    }
    const VectorXd Mv = data_.M * v;
    K_.setZero(c + 2 * k, c + 2 * k);
    rhs_.setZero(c + 2 * k);
    for (int i = 0; i < c; ++i) {
      for (int j = 0; j < c; ++j) K_(i, j) = data_.M(md.free[i], md.free[j]);
      rhs_[i] = Mv[md.free[i]];
    }
    K_.block(c, 0, 2 * k, c) = Jc;
    K_.block(0, c, c, 2 * k) = Jc.transpose();
    lu_.compute(K_);
    lu_.solve_in_place(rhs_);
    if (!rhs_.allFinite() && y.allFinite()) throw Singular{};
    raw_ = v;
    for (int i = 0; i < c; ++i) raw_[md.free[i]] = rhs_[i];
    y_plus.resize(2 * n_);
    y_plus.head(n_) = q;
    y_plus.tail(n_) = md.hold * raw_;
    impulse = -rhs_.tail(2 * k);
    return true;
  }

  // Kinetic, gravity (Pinocchio's, with the slope) and spring energy at y (contacts.py's energy), J.
  double energy(const VectorXd& y) {
    const auto q = y.head(n_), v = y.tail(n_);
    double e = pinocchio::computeKineticEnergy(model_, data_, q, v) + pinocchio::computePotentialEnergy(model_, data_, q);
    for (const Spring& s : springs_) e += s.energy(q[s.index]);
    return e;
  }

  // The flow [v; qdd] of the mode at y; its forces kept for the normal-force guards at y.
  void flow(const VectorXd& y, int mask, VectorXd& dy) {
    solve(y, mask, solved_qdd_, solved_lam_);
    solved_mask_ = mask;
    solved_y_ = y;
    dy.head(n_) = y.tail(n_);
    dy.tail(n_) = solved_qdd_;
  }

  double guard(const Guard& g, int mask, const VectorXd& y) {
    const auto q = y.head(n_);
    double value = 0.0;
    switch (g.kind) {
      case NORMAL_FORCE: {
        if (!(solved_mask_ == mask && solved_y_.size() == y.size() && solved_y_ == y)) {
          solve(y, mask, solved_qdd_, solved_lam_);
          solved_mask_ = mask;
          solved_y_ = y;
        }
        value = solved_lam_[2 * g.foot + 1];
        break;
      }
      case APEX: value = y[n_ + Z]; break;
      case BASE: value = y[Z]; break;
      default: {
        kinematics(q);
        if (g.kind == HEIGHT) {
          value = kin_.oMf[centre_[g.foot]].translation()[2] - radius_[g.foot];
        } else if (g.kind == LEAD) {
          double front = -INF;
          for (int f : mode(mask).feet) front = std::max(front, kin_.oMf[contact_[f]].translation()[0]);
          value = front - kin_.oMf[contact_[g.foot]].translation()[0];
        } else if (g.kind == MIDSTANCE) {
          value = y[X] - kin_.oMf[contact_[g.foot]].translation()[0];
        } else if (g.kind == HIP) {
          value = kin_.oMi[g.foot + 1].translation()[2];
        } else if (g.kind == LEG) {
          const auto d = kin_.oMf[centre_[g.foot]].translation() - kin_.oMi[hip_[g.foot] + 1].translation();
          value = std::hypot(d[0], d[2]);
        } else {
          throw std::invalid_argument("body core: unknown guard kind");
        }
      }
    }
    return g.sign * (value - g.offset);
  }

  // d f / dy of the mode's flow [v; qdd] (2n x 2n): contact_derivatives.py's flow_jacobian, the
  // KKT system differentiated with Pinocchio's RNEA derivatives and every stance foot's contact
  // point Hessian T(a, b) = w_min x J_max and third derivative (derivatives.py's point_third).
  MatrixXd flow_jacobian(const VectorXd& y, int mask) {
    const ModeData& md = mode(mask);
    VectorXd qdd, lam;
    solve(y, mask, qdd, lam);  // leaves the mode's KKT matrix factored in lu_
    const auto q = y.head(n_), v = y.tail(n_);
    const int k = (int)md.feet.size(), c = (int)md.free.size(), n = n_;
    MatrixXd dq = MatrixXd::Zero(n, n), dv = MatrixXd::Zero(n, n), da = MatrixXd::Zero(n, n);
    pinocchio::computeRNEADerivatives(model_, deriv_, q, v, qdd, dq, dv, da);
    pinocchio::computeJointJacobians(model_, deriv_, q);
    pinocchio::updateFramePlacements(model_, deriv_);
    MatrixXd g_lam = MatrixXd::Zero(n, n), rhs = MatrixXd::Zero(c + 2 * k, 2 * n);
    Eigen::Matrix3Xd jlin(3, n), axes(3, n);
    for (int f = 0; f < k; ++f) {
      const int frame = contact_[md.feet[f]];
      J6_.setZero();
      pinocchio::getFrameJacobian(model_, deriv_, frame, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
      jlin = J6_.topRows(3);
      J6_.setZero();
      pinocchio::getFrameJacobian(model_, deriv_, frame, pinocchio::WORLD, J6_);
      axes = J6_.bottomRows(3);
      auto T = [&](int a, int b) -> Eigen::Vector3d {
        return axes.col(std::min(a, b)).cross(jlin.col(std::max(a, b)));
      };
      auto U = [&](int i, int j, int kk) -> Eigen::Vector3d {
        const int m = std::min(i, j), M = std::max(i, j);
        Eigen::Vector3d out = axes.col(m).cross(T(M, kk));
        if (kk < m) out += axes.col(kk).cross(axes.col(m)).cross(jlin.col(M));
        return out;
      };
      const double lx = lam[2 * f], lz = lam[2 * f + 1];
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const Eigen::Vector3d t = T(i, j);
          g_lam(i, j) += t[0] * lx + t[2] * lz;
        }
      for (int kk = 0; kk < n; ++kk) {
        Eigen::Vector3d s = Eigen::Vector3d::Zero(), r = Eigen::Vector3d::Zero();
        for (int i = 0; i < n; ++i) {
          s += T(i, kk) * qdd[i];
          r += T(kk, i) * v[i];
          for (int j = 0; j < n; ++j) s += U(i, j, kk) * (v[i] * v[j]);
        }
        rhs(c + 2 * f, kk) = -s[0];
        rhs(c + 2 * f + 1, kk) = -s[2];
        rhs(c + 2 * f, n + kk) = -2.0 * r[0];
        rhs(c + 2 * f + 1, n + kk) = -2.0 * r[2];
      }
    }
    for (const Spring& s : springs_) dq(s.index, s.index) -= s.dforce(q[s.index]);
    for (int i = 0; i < c; ++i) {
      const int row = md.free[i];
      rhs.row(i).head(n) = -(dq.row(row) - g_lam.row(row));
      rhs.row(i).tail(n) = -dv.row(row);
    }
    lu_.solve_in_place(rhs);
    MatrixXd raw = MatrixXd::Zero(n, 2 * n);
    for (int i = 0; i < c; ++i) raw.row(md.free[i]) = rhs.row(i);
    MatrixXd out = MatrixXd::Zero(2 * n, 2 * n);
    out.topRightCorner(n, n).setIdentity();
    out.bottomRows(n) = md.hold * raw;
    return out;
  }

  // Y = dy/dy0 carried from t0 to t1 along a recorded piece of the mode (its steps' dense output:
  // t_old, t, y_old and the 7 coefficient rows F, as integrate records them): dY/dt = A(y(t)) Y
  // by the same DOP853 at rtol, atol (stride_variational.py).
  MatrixXd sensitivity(int mask, const std::vector<double>& t_old, const std::vector<double>& t_new,
                       const MatrixXd& y_old, const MatrixXd& F, double t0, double t1, const MatrixXd& Y0, double rtol,
                       double atol, long max_calls) {
    const int size = (int)Y0.rows(), cols = (int)Y0.cols(), steps = (int)t_new.size();
    if (steps == 0 || y_old.rows() != steps || F.rows() != steps || y_old.cols() != size || F.cols() != 7 * size)
      throw std::invalid_argument("body core: a recorded piece's steps do not match the state");
    VectorXd yt(size);
    auto dense = [&](double t) {
      int s = 0;
      while (s + 1 < steps && t > t_new[s]) ++s;
      const double x = (t - t_old[s]) / (t_new[s] - t_old[s]);
      for (int i = 0; i < size; ++i) {
        double value = 0.0;
        for (int r = 0; r < dop853::INTERPOLATOR_POWER; ++r) {
          value += F(s, (dop853::INTERPOLATOR_POWER - 1 - r) * size + i);
          value *= r % 2 == 0 ? x : 1 - x;
        }
        yt[i] = value + y_old(s, i);
      }
    };
    long calls = 0;
    auto fun = [&](double t, const VectorXd& z, VectorXd& dz) {
      if (++calls > max_calls) throw WorkLimit{};
      dense(t);
      const MatrixXd A = flow_jacobian(yt, mask);
      Eigen::Map<const MatrixXd> Y(z.data(), size, cols);
      Eigen::Map<MatrixXd>(dz.data(), size, cols) = A * Y;
    };
    VectorXd z0 = Eigen::Map<const VectorXd>(Y0.data(), (long)size * cols);
    if (!(t1 > t0)) return Y0;
    Dop853<decltype(fun)> solver(fun, t0, z0, t1, rtol, atol);
    for (long step = 1; !solver.finished; ++step) {
      check_signals(step);
      if (!solver.step()) throw std::runtime_error("body core: the variational equations' step size underflowed");
    }
    return Eigen::Map<const MatrixXd>(solver.y.data(), size, cols);
  }

  // The mode integrated from (t0, y0) to its first guard crossed going down, as solve_ivp with
  // terminal events and (record) dense output does it.
  ModeOut integrate(int mask, double t0, const VectorXd& y0, const std::vector<Guard>& guards, double max_time,
                    double rtol, double atol, long max_calls, bool record) {
    mode(mask);
    ModeOut out;
    if (record) out.ts.push_back(t0);
    long calls = 0;
    auto fun = [&](double, const VectorXd& y, VectorXd& dy) {
      if (++calls > max_calls) throw WorkLimit{};
      flow(y, mask, dy);
    };
    const int ng = (int)guards.size();
    auto end = [&](int code, double t, const VectorXd& y) {
      out.end = code;
      out.t = t;
      out.y = y;
      out.calls = calls;
      return out;
    };
    try {
      Dop853<decltype(fun)> solver(fun, t0, y0, t0 + max_time, rtol, atol);
      std::vector<double> g(ng), g_new(ng);
      for (int i = 0; i < ng; ++i) g[i] = guard(guards[i], mask, y0);
      for (long step = 1;; ++step) {
        check_signals(step);
        if (!solver.step()) return end(FAILED, t0, y0);
        for (int i = 0; i < ng; ++i) g_new[i] = guard(guards[i], mask, solver.y);
        bool dense = false;
        if (record) {
          solver.dense_output();
          dense = true;
          out.step_t_old.push_back(solver.t_old);
          out.step_t.push_back(solver.t);
          out.step_y_old.push_back(solver.y_old);
          out.step_F.push_back(solver.dense_F());
        }
        int first = -1;
        double root = 0.0;
        for (int i = 0; i < ng; ++i) {
          if (!(g[i] >= 0 && g_new[i] <= 0)) continue;
          if (!dense) {
            solver.dense_output();
            dense = true;
          }
          const Guard& gi = guards[i];
          const double r =
              brentq([&](double tt) { return guard(gi, mask, solver.sol(tt)); }, solver.t_old, solver.t);
          if (first < 0 || r < root) {
            first = i;
            root = r;
          }
        }
        if (first >= 0) {
          if (record) out.ts.push_back(root);
          out.guard = first;
          return end(HIT, root, solver.sol(root));
        }
        if (record) out.ts.push_back(solver.t);
        g = g_new;
        if (solver.finished) return end(TIMEOUT, solver.t, solver.y);
      }
    } catch (const WorkLimit&) {
      return end(WORK_LIMIT, t0, y0);
    } catch (const Singular&) {
      return end(SINGULAR, t0, y0);
    }
  }

 private:
  const ModeData& mode(int mask) const {
    const auto it = modes_.find(mask);
    if (it == modes_.end()) throw std::invalid_argument("body core: mode not set (set_mode)");
    return it->second;
  }

  void kinematics(const Eigen::Ref<const VectorXd>& q) {
    if (kin_q_.size() == q.size() && kin_q_ == q) return;
    pinocchio::framesForwardKinematics(model_, kin_, q);
    kin_q_ = q;
  }

  pinocchio::Model model_;
  pinocchio::Data data_, kin_, deriv_;
  std::vector<int> centre_, contact_;
  std::vector<double> radius_;
  std::vector<int> hip_;
  std::vector<Spring> springs_;
  std::map<int, ModeData> modes_;
  int n_ = 0;
  pinocchio::Data::Matrix6x J6_;
  VectorXd rhs_, raw_, tau_, kin_q_, solved_y_, solved_qdd_, solved_lam_;
  int solved_mask_ = -1;
  MatrixXd K_;
  SmallLU lu_;
};

void register_body(nb::module_& m) {
  nb::dict kinds, ends;
  kinds["normal_force"] = int(NORMAL_FORCE);
  kinds["height"] = int(HEIGHT);
  kinds["lead"] = int(LEAD);
  kinds["apex"] = int(APEX);
  kinds["midstance"] = int(MIDSTANCE);
  kinds["base"] = int(BASE);
  kinds["hip"] = int(HIP);
  kinds["leg"] = int(LEG);
  ends["hit"] = int(HIT);
  ends["timeout"] = int(TIMEOUT);
  ends["failed"] = int(FAILED);
  ends["work_limit"] = int(WORK_LIMIT);
  ends["singular"] = int(SINGULAR);
  m.attr("BODY_GUARD_CODES") = kinds;
  m.attr("BODY_END_CODES") = ends;
  nb::class_<BodyCore>(m, "BodyCore")
      .def(nb::init<const std::string&, std::vector<int>, std::vector<int>, std::vector<double>, std::vector<int>,
                    const std::vector<int>&, const std::vector<int>&, const std::vector<double>&,
                    const std::vector<double>&>(),
           nb::arg("model"), nb::arg("centre"), nb::arg("contact"), nb::arg("radius"), nb::arg("hip"),
           nb::arg("spring_index"), nb::arg("spring_law"), nb::arg("spring_k"), nb::arg("spring_rest"))
      .def_prop_ro("nv", &BodyCore::nv)
      .def("set_mode", &BodyCore::set_mode, nb::arg("mask"), nb::arg("feet"), nb::arg("free"), nb::arg("hold"))
      .def("has_mode", &BodyCore::has_mode, nb::arg("mask"))
      .def(
          "flow",
          [](BodyCore& c, const VectorXd& y, int mask) {
            c.check_state(y);
            VectorXd dy(y.size());
            c.flow(y, mask, dy);
            return dy;
          },
          nb::arg("y"), nb::arg("mask"))
      .def(
          "forces",
          [](BodyCore& c, int mask, const VectorXd& y) {
            c.check_state(y);
            VectorXd qdd, lam;
            c.solve(y, mask, qdd, lam);
            return std::make_tuple(qdd, lam);
          },
          nb::arg("mask"), nb::arg("y"))
      .def(
          "impact",
          [](BodyCore& c, int mask, const VectorXd& y, double dependent) {
            c.check_state(y);
            VectorXd y_plus, impulse;
            const bool ok = c.impact(y, mask, dependent, y_plus, impulse);
            return std::make_tuple(ok, y_plus, impulse);
          },
          nb::arg("mask"), nb::arg("y"), nb::arg("dependent"))
      .def(
          "energy",
          [](BodyCore& c, const VectorXd& y) {
            c.check_state(y);
            return c.energy(y);
          },
          nb::arg("y"))
      .def(
          "flow_jacobian",
          [](BodyCore& c, const VectorXd& y, int mask) {
            c.check_state(y);
            return c.flow_jacobian(y, mask);
          },
          nb::arg("y"), nb::arg("mask"))
      .def(
          "sensitivity",
          [](BodyCore& c, int mask, const std::vector<double>& t_old, const std::vector<double>& t_new,
             const MatrixXd& y_old, const MatrixXd& F, double t0, double t1, const MatrixXd& Y0, double rtol,
             double atol, long max_calls) {
            if (Y0.rows() != 2 * c.nv()) throw std::invalid_argument("body core: Y0 has 2 nv rows");
            return c.sensitivity(mask, t_old, t_new, y_old, F, t0, t1, Y0, rtol, atol, max_calls);
          },
          nb::arg("mask"), nb::arg("t_old"), nb::arg("t_new"), nb::arg("y_old"), nb::arg("F"), nb::arg("t0"),
          nb::arg("t1"), nb::arg("Y0"), nb::arg("rtol"), nb::arg("atol"), nb::arg("max_calls"))
      .def(
          "guard",
          [](BodyCore& c, int kind, int foot, double offset, double sign, int mask, const VectorXd& y) {
            c.check_state(y);
            return c.guard(Guard{kind, foot, offset, sign}, mask, y);
          },
          nb::arg("kind"), nb::arg("foot"), nb::arg("offset"), nb::arg("sign"), nb::arg("mask"), nb::arg("y"))
      .def(
          "integrate",
          [](BodyCore& c, int mask, double t0, const VectorXd& y0, const std::vector<std::tuple<int, int, double, double>>& specs,
             double max_time, double rtol, double atol, long max_calls, bool record) {
            c.check_state(y0);
            std::vector<Guard> guards;
            for (const auto& [kind, foot, offset, sign] : specs) {
              c.check_guard(kind, foot);
              guards.push_back(Guard{kind, foot, offset, sign});
            }
            ModeOut out = c.integrate(mask, t0, y0, guards, max_time, rtol, atol, max_calls, record);
            const int steps = (int)out.step_t.size();
            MatrixXd y_old(steps, y0.size()), F(steps, 7 * y0.size());
            for (int i = 0; i < steps; ++i) {
              y_old.row(i) = out.step_y_old[i];
              F.row(i) = out.step_F[i];
            }
            return std::make_tuple(out.end, out.guard, out.t, out.y, out.calls, out.ts, out.step_t_old, out.step_t,
                                   y_old, F);
          },
          nb::arg("mask"), nb::arg("t0"), nb::arg("y0"), nb::arg("guards"), nb::arg("max_time"), nb::arg("rtol"),
          nb::arg("atol"), nb::arg("max_calls"), nb::arg("record"));
}

}  // namespace hopper::body
