// The compiled core of hopper-pin: the hybrid step (flight, touchdown impact, stance, liftoff,
// apex) of a planar hopper on Pinocchio's C++ API, integrated by a DOP853 that follows
// scipy.integrate.solve_ivp step for step (tables, initial step, error norm, step control, dense
// output, event location by Brent's method on the dense output), so that it agrees with the
// Python path (hopper_pin/hybrid.py, the reference) to round-off.
//
// Conventions are the Python path's (docs/conventions.md): y = [q, v], M qdd + h = tau + J^T lambda,
// the stance and impact KKT systems solved directly (the foot is massless), held joints at rest in
// flight. The model comes from Python (Model::saveToString), already loaded and checked there.
#include <dlfcn.h>

#include <algorithm>
#include <functional>
#include <array>
#include <atomic>
#include <exception>
#include <cmath>
#include <memory>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Dense>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/model.hpp>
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

namespace hopper {

using CRef = Eigen::Ref<const VectorXd>;

// The guards the core evaluates (hybrid/phases.py names them), each g(y) = 0 crossed going down.
enum Guard { TOUCHDOWN = 0, LIFTOFF = 1, TRUNK = 2, HIP = 3, COLLAPSE = 4, APEX = 5, BOTTOM = 6 };
enum Mode { FLIGHT = 0, STANCE = 1 };
// The resets it applies at an exit: none, the touchdown impact, the held joints back to rest.
enum Reset { NO_RESET = 0, IMPACT = 1, HELD = 2 };
// Where an exit leads besides a phase of the table: the section (the step ends) or a fall.
enum Next { TO_SECTION = -1, TO_FALL = -2 };

// One phase of the hybrid system's table (hybrid/phases.py, handed over by Core::set_phases):
// its mode and its exits in order, each a guard, the event it records (-1 for a fall), the reset
// it applies and the phase it leads to (an index, or a Next).
struct PhaseTable {
  Mode mode;
  std::vector<int> guards, events, resets, next;
};

// How a phase ended.
enum PhaseEnd { HIT = 0, TIMEOUT = 1, FAILED = 2, WORK_LIMIT = 3, NOT_FINITE_HIT = 4 };
// How a simulation fell outside a phase.
enum StepFall { NOT_FINITE_APEX = 5, FOOT_BELOW_APEX = 6 };
// The events of a step (EVENT_CODES).
enum EventKind { EV_TOUCHDOWN = 0, EV_LIFTOFF = 1, EV_APEX = 2, EV_BOTTOM = 3 };

struct WorkLimit {};

constexpr double RATE_STEP = 1e-6;  // phases.py's RATE_STEP

// The generated tier (hopper_pin/codegen.py): C code that CasADi generated from Pinocchio's own
// algorithms on casadi::SX for one model, compiled into a shared library. hopper_stance_terms(q, v)
// gives M, h, the contact point's x and z Jacobian rows and its drift acceleration (the classical
// acceleration at zero qdd); hopper_flight_acc(q, v, tau) the flight ABA on the locked model.
using GenInt = long long int;
using GenEval = int (*)(const double**, double**, GenInt*, double*, int);
using GenWork = int (*)(GenInt*, GenInt*, GenInt*, GenInt*);

struct GenFunction {
  GenEval eval = nullptr;
  GenInt sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
};

struct Generated {
  void* handle = nullptr;
  GenFunction terms, flight, terms_jac, flight_jac;
  explicit Generated(const std::string& path) {
    handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) throw std::invalid_argument(std::string("generated code: ") + dlerror());
    terms = function("hopper_stance_terms", true);
    terms_jac = function("hopper_stance_jac", true);
    flight = function("hopper_flight_acc", false);
    flight_jac = function("hopper_flight_jac", false);
  }
  GenInt most(GenInt GenFunction::*size) const {
    return std::max({terms.*size, flight.*size, terms_jac.*size, flight_jac.*size});
  }
  ~Generated() {
    if (handle) dlclose(handle);
  }
  Generated(const Generated&) = delete;
  Generated& operator=(const Generated&) = delete;

 private:
  GenFunction function(const std::string& name, bool required) {
    GenFunction f;
    f.eval = reinterpret_cast<GenEval>(dlsym(handle, name.c_str()));
    auto work = reinterpret_cast<GenWork>(dlsym(handle, (name + "_work").c_str()));
    if (!f.eval || !work) {
      if (required) throw std::invalid_argument("generated code: no " + name + " in the library");
      return GenFunction{};
    }
    work(&f.sz_arg, &f.sz_res, &f.sz_iw, &f.sz_w);
    return f;
  }
};

// The stance and impact KKT systems [[M, J^T], [J, 0]] [x; mu] = [r; c], J the contact point's
// x and z rows. Where J's first two columns are the identity (the planar base's aligned x and z
// joints, for which Pinocchio gives exactly that), by the null-space method: x = Z x_r + [c; 0]
// with Z = [-J_r; I], (Z^T M Z) x_r = Z^T (r - M [c; 0]) by L D L^T (Z^T M Z is positive
// definite exactly when the KKT matrix is regular, also with a massless foot), and
// mu = (r - M x)[0:2]. Otherwise by LU with partial pivoting of the whole matrix. A singular
// system gives non-finite solutions, which the integration reports as a non-finite state.
struct KKTSolver {
  bool reduced = false;
  int n = 0, m = 0;
  MatrixXd M, J;  // (n x n), (2 x n)
  MatrixXd L;  // Z^T M Z = L D L^T, (n - 2) x (n - 2): L below the diagonal (unit diagonal), 1 / D on it
  MatrixXd full;  // the whole matrix, where not reduced
  SmallLU lu;
  VectorXd w, xr, D;

  template <class Row>
  void factor(const MatrixXd& mass, const Row& j_x, const Row& j_z) {
    n = (int)mass.rows();
    m = n - 2;
    M = mass;
    J.resize(2, n);
    J.row(0) = j_x;
    J.row(1) = j_z;
    reduced = n > 2 && J(0, 0) == 1.0 && J(0, 1) == 0.0 && J(1, 0) == 0.0 && J(1, 1) == 1.0;
    if (!reduced) {
      full.setZero(n + 2, n + 2);
      full.topLeftCorner(n, n) = M;
      full.block(0, n, n, 2) = J.transpose();
      full.block(n, 0, 2, n) = J;
      lu.compute(full);
      return;
    }
    // Z^T M Z = MZ[2:, :] - J_r^T MZ[:2, :] with MZ = M Z = M[:, 2:] - M[:, :2] J_r (lower part)
    L.resize(m, m);
    w.resize(n);
    xr.resize(m);
    D.resize(m);
    for (int j = 0; j < m; ++j) {
      const double jx = J(0, 2 + j), jz = J(1, 2 + j);
      const double mz0 = M(0, 2 + j) - M(0, 0) * jx - M(0, 1) * jz;
      const double mz1 = M(1, 2 + j) - M(1, 0) * jx - M(1, 1) * jz;
      for (int i = j; i < m; ++i) {
        const double mzi = M(2 + i, 2 + j) - M(2 + i, 0) * jx - M(2 + i, 1) * jz;
        L(i, j) = mzi - J(0, 2 + i) * mz0 - J(1, 2 + i) * mz1;
      }
    }
    for (int j = 0; j < m; ++j) {
      double d = L(j, j);
      for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k) * D[k];
      D[j] = d;
      const double inv = 1.0 / d;
      L(j, j) = inv;
      for (int i = j + 1; i < m; ++i) {
        double v = L(i, j);
        for (int k = 0; k < j; ++k) v -= L(i, k) * L(j, k) * D[k];
        L(i, j) = v * inv;
      }
    }
  }

  // Each column of rhs, [r; c] ((n + 2) rows), becomes [x; mu].
  template <class B>
  void solve_in_place(B& rhs) {
    if (!reduced) {
      lu.solve_in_place(rhs);
      return;
    }
    for (long col = 0; col < rhs.cols(); ++col) {
      const double c0 = rhs(n, col), c1 = rhs(n + 1, col);
      for (int i = 0; i < n; ++i) w[i] = rhs(i, col) - M(i, 0) * c0 - M(i, 1) * c1;
      for (int i = 0; i < m; ++i) xr[i] = w[2 + i] - J(0, 2 + i) * w[0] - J(1, 2 + i) * w[1];
      for (int i = 0; i < m; ++i)
        for (int k = 0; k < i; ++k) xr[i] -= L(i, k) * xr[k];
      for (int i = 0; i < m; ++i) xr[i] *= L(i, i);
      for (int i = m - 1; i >= 0; --i)
        for (int k = i + 1; k < m; ++k) xr[i] -= L(k, i) * xr[k];
      double x0 = c0, x1 = c1;
      for (int i = 0; i < m; ++i) {
        x0 -= J(0, 2 + i) * xr[i];
        x1 -= J(1, 2 + i) * xr[i];
      }
      double mu0 = rhs(0, col) - M(0, 0) * x0 - M(0, 1) * x1, mu1 = rhs(1, col) - M(1, 0) * x0 - M(1, 1) * x1;
      for (int i = 0; i < m; ++i) {
        mu0 -= M(0, 2 + i) * xr[i];
        mu1 -= M(1, 2 + i) * xr[i];
      }
      rhs(0, col) = x0;
      rhs(1, col) = x1;
      for (int i = 0; i < m; ++i) rhs(2 + i, col) = xr[i];
      rhs(n, col) = mu0;
      rhs(n + 1, col) = mu1;
    }
  }

  MatrixXd solve(const MatrixXd& rhs) {
    MatrixXd x = rhs;
    solve_in_place(x);
    return x;
  }
};

class Core;

// Per-call scratch: Pinocchio's Data and buffers (a Core is shared by threads, a Work is not).
struct Work {
  pinocchio::Data data;
  pinocchio::Data flight_data;
  VectorXd tau, qf, vf, tauf, q, h, sol;
  VectorXd rhs;
  pinocchio::Data::Matrix6x J6;
  KKTSolver kkt;  // the last stance or impact system, factored
  // the generated tier's buffers (used where use_generated: the right-hand sides and the flow
  // Jacobians; the direct derivatives read Pinocchio's Data after a direct call)
  bool use_generated = false;
  std::vector<const double*> gen_arg;
  std::vector<double*> gen_res;
  std::vector<GenInt> gen_iw;
  std::vector<double> gen_w;
  MatrixXd gen_M, gen_J;
  VectorXd gen_h, gen_acc;
  MatrixXd gen_dM, gen_dhq, gen_dhv, gen_dJ, gen_daq, gen_dav;  // the stance terms' Jacobians
  MatrixXd gen_fdq, gen_fdv, gen_fdt;  // the flight ABA's Jacobians
  VectorXd flight_y;  // a flight state with the held joints at rest
  VectorXd flight_acc;  // the locked model's accelerations
  Eigen::LLT<MatrixXd> flight_llt;  // its mass matrix, factored
  // the last stance solve's state and ground force (the liftoff guard at the solver's accepted
  // point reuses it), the last configuration's hip and foot (x, z) (the guards of a point share
  // them), and a stance acceleration's scratch
  VectorXd stance_y, kin_q, qdd;
  MatrixXd dkkt;  // the differentiated stance KKT system's right-hand side, then its solution
  MatrixXd dkkt_y;  // dkkt times a sensitivity, then solved
  Eigen::Vector2d stance_lambda, kin_hip, kin_foot;
  explicit Work(const Core& core, bool generated = true);
};

class Core {
 public:
  pinocchio::Model model;
  pinocchio::Model flight_model;
  bool has_flight_model = false;
  pinocchio::FrameIndex contact = 0, foot = 0;
  pinocchio::JointIndex hip = 0;
  double radius = 0.0;
  std::vector<Spring> springs;
  std::vector<int> held, free_, section;
  std::vector<double> rest;
  std::vector<PhaseTable> phases;  // the hybrid system's table (set_phases)
  int n = 0;
  std::shared_ptr<const Generated> generated;
  // Changes whenever what a Work is built from changes (thread_work keys its Work by it).
  std::uint64_t id = next_id();

  static std::uint64_t next_id() {
    static std::atomic<std::uint64_t> counter{0};
    return ++counter;
  }
  bool generated_flight = true;  // false where the held joints' rests differ from the generated lock

  Core(const std::string& model_text, const std::string& flight_text, int contact_frame, int foot_frame,
       int hip_joint, double foot_radius, const std::vector<int>& spring_index,
       const std::vector<int>& spring_law, const std::vector<double>& spring_k,
       const std::vector<double>& spring_rest, const std::vector<int>& held_index,
       const std::vector<double>& held_rest, const std::vector<int>& section_index) {
    model.loadFromString(model_text);
    if (!flight_text.empty()) {
      flight_model.loadFromString(flight_text);
      has_flight_model = true;
    }
    n = model.nv;
    if (model.nq != model.nv) throw std::invalid_argument("compiled core: nq != nv");
    auto check = [&](bool ok, const char* what) {
      if (!ok) throw std::invalid_argument(std::string("compiled core: bad ") + what);
    };
    check(contact_frame >= 0 && contact_frame < (int)model.nframes, "contact frame");
    check(foot_frame >= 0 && foot_frame < (int)model.nframes, "foot frame");
    check(hip_joint > 0 && hip_joint < (int)model.njoints, "hip joint");
    contact = contact_frame;
    foot = foot_frame;
    hip = hip_joint;
    radius = foot_radius;
    const size_t ns = spring_index.size();
    check(spring_law.size() == ns && spring_k.size() == ns && spring_rest.size() == ns, "springs");
    for (size_t i = 0; i < ns; ++i) {
      check(spring_index[i] >= 0 && spring_index[i] < n, "spring index");
      check(spring_law[i] >= LINEAR && spring_law[i] <= EXPONENTIAL, "spring law");
      springs.push_back({spring_index[i], spring_law[i], spring_k[i], spring_rest[i]});
    }
    check(held_index.size() == held_rest.size(), "held joints");
    held = held_index;
    rest = held_rest;
    for (int i : held) check(i >= 3 && i < n, "held index");
    for (int i = 0; i < n; ++i)
      if (std::find(held.begin(), held.end(), i) == held.end()) free_.push_back(i);
    if (has_flight_model) check(flight_model.nv == (int)free_.size(), "flight model size");
    section = section_index;
    for (int i : section) check(i >= 0 && i < 2 * n, "section index");
  }

  // The hybrid system's table, row by row (phase i: modes[i] and its exits' guards, events,
  // resets and next phases); phase 0 starts a step at the section.
  void set_phases(const std::vector<int>& modes, const std::vector<std::vector<int>>& guards,
                  const std::vector<std::vector<int>>& events, const std::vector<std::vector<int>>& resets,
                  const std::vector<std::vector<int>>& next) {
    const size_t np = modes.size();
    auto check = [&](bool ok, const char* what) {
      if (!ok) throw std::invalid_argument(std::string("compiled core: bad phase table (") + what + ")");
    };
    check(np > 0 && guards.size() == np && events.size() == np && resets.size() == np && next.size() == np,
          "sizes");
    std::vector<PhaseTable> table;
    for (size_t i = 0; i < np; ++i) {
      const size_t ne = guards[i].size();
      check(ne > 0 && events[i].size() == ne && resets[i].size() == ne && next[i].size() == ne, "exits");
      check(modes[i] == FLIGHT || modes[i] == STANCE, "mode");
      for (size_t e = 0; e < ne; ++e) {
        check(guards[i][e] >= TOUCHDOWN && guards[i][e] <= BOTTOM, "guard");
        check(events[i][e] >= -1 && events[i][e] <= EV_BOTTOM, "event");
        check(resets[i][e] >= NO_RESET && resets[i][e] <= HELD, "reset");
        check(next[i][e] >= TO_FALL && next[i][e] < (int)np, "next phase");
        check((next[i][e] == TO_FALL) == (events[i][e] < 0), "fall without event");
        const int g = guards[i][e];
        check(next[i][e] == TO_FALL || g == TOUCHDOWN || g == LIFTOFF || g == APEX || g == BOTTOM,
              "a transition at a guard without a gradient");
      }
      table.push_back({(Mode)modes[i], guards[i], events[i], resets[i], next[i]});
    }
    // every walk along the transitions reaches the section or a fall: no loop among the phases
    std::vector<int> state(np, 0);  // 0 unseen, 1 on the path, 2 done
    std::function<bool(int)> loops = [&](int i) {
      if (state[i] == 1) return true;
      if (state[i] == 2) return false;
      state[i] = 1;
      for (int to : table[i].next)
        if (to >= 0 && loops(to)) return true;
      state[i] = 2;
      return false;
    };
    for (size_t i = 0; i < np; ++i) check(!loops((int)i), "a loop of phases that never reaches the section");
    check(phases.empty(), "set twice");
    phases = std::move(table);
  }

  // --- dynamics terms -------------------------------------------------------------------
  void spring_forces(CRef q, VectorXd& tau) const {
    tau.setZero(n);
    for (const auto& s : springs) tau[s.index] = s.force(q[s.index]);
  }

  const MatrixXd& mass_matrix(Work& w, CRef q) const {
    pinocchio::crba(model, w.data, q);
    w.data.M.triangularView<Eigen::StrictlyLower>() = w.data.M.transpose().triangularView<Eigen::StrictlyLower>();
    return w.data.M;
  }

  // The KKT system of the stance and impact, factored into w.kkt, with J the contact point's x
  // and z rows (into w.J6) after a kinematics pass (data.oMi current).
  void contact_kkt(Work& w, const MatrixXd& M) const {
    w.J6.setZero();
    pinocchio::getFrameJacobian(model, w.data, contact, pinocchio::LOCAL_WORLD_ALIGNED, w.J6);
    w.kkt.factor(M, w.J6.row(0), w.J6.row(2));
  }

  // Stance: accelerations and ground force (N) from the KKT system.
  void stance(Work& w, const VectorXd& y, VectorXd& qdd, Eigen::Vector2d& lambda) const {
    const CRef q = y.head(n), v = y.tail(n);
    double acc_x, acc_z;
    if (w.use_generated) {
      const double* in[2] = {y.data(), y.data() + n};
      double* out[4] = {w.gen_M.data(), w.gen_h.data(), w.gen_J.data(), w.gen_acc.data()};
      call(generated->terms, w, in, 2, out, 4);
      w.h = w.gen_h;
      w.kkt.factor(w.gen_M, w.gen_J.row(0), w.gen_J.row(1));
      acc_x = w.gen_acc[0];
      acc_z = w.gen_acc[1];
    } else {
      // crba in the WORLD convention leaves the placements and joint Jacobians in data, and the
      // RNEA of nonLinearEffects the joints' velocities and their accelerations at qdd = 0 with
      // gravity (a_gf): the contact joint's without gravity is a_gf + oMi^-1 g. Two passes fewer
      // than forwardKinematics and computeJointJacobians.
      pinocchio::crba(model, w.data, q, pinocchio::Convention::WORLD);
      w.data.M.triangularView<Eigen::StrictlyLower>() = w.data.M.transpose().triangularView<Eigen::StrictlyLower>();
      w.h = pinocchio::nonLinearEffects(model, w.data, q, v);
      const pinocchio::JointIndex joint = model.frames[contact].parentJoint;
      w.data.a[joint] = w.data.a_gf[joint] + w.data.oMi[joint].actInv(pinocchio::Motion(model.gravity));
      contact_kkt(w, w.data.M);
      const Eigen::Vector3d acc =
          pinocchio::getFrameClassicalAcceleration(model, w.data, contact, pinocchio::LOCAL_WORLD_ALIGNED).linear();
      acc_x = acc[0];
      acc_z = acc[2];
    }
    spring_forces(q, w.tau);
    w.rhs.head(n) = w.tau - w.h;
    w.rhs[n] = -acc_x;
    w.rhs[n + 1] = -acc_z;
    w.sol = w.rhs;
    w.kkt.solve_in_place(w.sol);
    qdd = w.sol.head(n);
    lambda = -w.sol.tail(2);
    w.stance_y = y;
    w.stance_lambda = lambda;
  }

  // One call of a generated function on w's scratch (arguments and results by pointer).
  static void call(const GenFunction& f, Work& w, const double* const* in, int n_in, double* const* out,
                   int n_out) {
    std::copy(in, in + n_in, w.gen_arg.begin());
    std::copy(out, out + n_out, w.gen_res.begin());
    if (f.eval(w.gen_arg.data(), w.gen_res.data(), w.gen_iw.data(), w.gen_w.data(), 0) != 0)
      throw std::runtime_error("generated code: evaluation failed");
  }

  // Load the generated tier from a shared library (hopper_pin/codegen.py builds it); Works made
  // after this use it. The caller checks it against the direct calls (check_generated).
  void load_generated(const std::string& path) {
    auto g = std::make_shared<Generated>(path);
    if (has_flight_model && !(g->flight.eval && g->flight_jac.eval))
      throw std::invalid_argument("generated code: no flight functions");
    generated = g;
    id = next_id();
  }

  // This core with other spring rests and held joints' rests (a controller's inputs), in
  // microseconds instead of a model's serialization: the flight model is locked again at the new
  // rests as dynamics.py's _locked_model does (pinocchio::buildReducedModel on the neutral
  // configuration with the held joints at rest); where a held rest changes, flight runs on direct
  // calls (the generated flight code is for the old lock) and stance stays on generated code.
  Core with_rest(const std::vector<double>& spring_rest, const std::vector<double>& held_rest) const {
    if (spring_rest.size() != springs.size() || held_rest.size() != rest.size())
      throw std::invalid_argument("compiled core: bad rest sizes");
    Core c(*this);
    c.id = next_id();
    for (size_t i = 0; i < springs.size(); ++i) c.springs[i].rest = spring_rest[i];
    if (held_rest != rest) {
      c.rest = held_rest;
      c.generated_flight = false;
      if (has_flight_model) {
        std::vector<pinocchio::JointIndex> lock;
        for (int i : held) lock.push_back((pinocchio::JointIndex)(i + 1));
        VectorXd q = pinocchio::neutral(model);
        for (size_t j = 0; j < held.size(); ++j) q[held[j]] = held_rest[j];
        c.flight_model = pinocchio::Model();
        pinocchio::buildReducedModel(model, lock, q, c.flight_model);
      }
    }
    return c;
  }

  // The largest relative difference between generated and direct terms (below, after the
  // derivatives).
  double check_generated(const MatrixXd& Y) const;

  void stance_flow(Work& w, const VectorXd& y, VectorXd& dy) const {
    Eigen::Vector2d lambda;
    stance(w, y, w.qdd, lambda);
    dy.resize(2 * n);
    dy.head(n) = y.tail(n);
    dy.tail(n) = w.qdd;
  }

  void flight_flow(Work& w, const VectorXd& y, VectorXd& dy) const {
    w.q = y.head(n);
    VectorXd& q = w.q;
    const CRef v = y.tail(n);
    spring_forces(q, w.tau);
    dy.setZero(2 * n);
    dy.head(n) = v;
    for (int i : held) dy[i] = 0.0;
    const int nf = (int)free_.size();
    w.qf.resize(nf);
    w.vf.resize(nf);
    w.tauf.resize(nf);
    if (has_flight_model) {
      for (int j = 0; j < nf; ++j) {
        w.qf[j] = q[free_[j]];
        w.vf[j] = v[free_[j]];
        w.tauf[j] = w.tau[free_[j]];
      }
      if (w.use_generated && generated_flight && generated->flight.eval) {
        const double* in[3] = {w.qf.data(), w.vf.data(), w.tauf.data()};
        double* out[1] = {w.gen_acc.data()};
        call(generated->flight, w, in, 3, out, 1);
        for (int j = 0; j < nf; ++j) dy[n + free_[j]] = w.gen_acc[j];
        return;
      }
      // M_f qdd_f = tau_f - h_f on the locked model by Cholesky (the loader checks that M_f is
      // regular; where it is not, the accelerations are NaN, a non-finite state), about a fifth
      // cheaper than Pinocchio's ABA on these short chains
      pinocchio::crba(flight_model, w.flight_data, CRef(w.qf));
      MatrixXd& Mf = w.flight_data.M;
      Mf.triangularView<Eigen::StrictlyLower>() = Mf.transpose().triangularView<Eigen::StrictlyLower>();
      w.flight_acc = w.tauf - pinocchio::nonLinearEffects(flight_model, w.flight_data, CRef(w.qf), CRef(w.vf));
      w.flight_llt.compute(Mf);
      if (w.flight_llt.info() == Eigen::Success)
        w.flight_llt.solveInPlace(w.flight_acc);
      else
        w.flight_acc.setConstant(std::numeric_limits<double>::quiet_NaN());
      for (int j = 0; j < nf; ++j) dy[n + free_[j]] = w.flight_acc[j];
      return;
    }
    for (size_t j = 0; j < held.size(); ++j) q[held[j]] = rest[j];
    const MatrixXd& M = mass_matrix(w, q);
    const VectorXd h = pinocchio::nonLinearEffects(model, w.data, CRef(q), v);
    MatrixXd Mf(nf, nf);
    for (int a = 0; a < nf; ++a) {
      w.tauf[a] = w.tau[free_[a]] - h[free_[a]];
      for (int b = 0; b < nf; ++b) Mf(a, b) = M(free_[a], free_[b]);
    }
    const VectorXd a = Mf.partialPivLu().solve(w.tauf);
    for (int j = 0; j < nf; ++j) dy[n + free_[j]] = a[j];
  }

  void flow(Work& w, Mode mode, const VectorXd& y, VectorXd& dy) const {
    if (mode == STANCE)
      stance_flow(w, y, dy);
    else
      flight_flow(w, y, dy);
  }

  // Touchdown: the inelastic impact, y+ and the impulse (N s).
  void impact(Work& w, const VectorXd& y, VectorXd& y_plus, Eigen::Vector2d& impulse) const {
    const VectorXd q = y.head(n), v = y.tail(n);
    const VectorXd zero = VectorXd::Zero(n);
    const MatrixXd M = mass_matrix(w, q);
    pinocchio::forwardKinematics(model, w.data, CRef(q), CRef(v), CRef(zero));
    pinocchio::computeJointJacobians(model, w.data);
    contact_kkt(w, M);
    w.rhs.setZero(n + 2);
    w.rhs.head(n) = M * v;
    w.sol = w.rhs;
    w.kkt.solve_in_place(w.sol);
    y_plus.resize(2 * n);
    y_plus.head(n) = q;
    y_plus.tail(n) = w.sol.head(n);
    impulse = -w.sol.tail(2);
  }

  // (The guards of one point share one kinematics pass: the last configuration's is kept.)
  void hip_and_foot(Work& w, const VectorXd& y, Eigen::Vector2d& hip_xz, Eigen::Vector2d& foot_xz) const {
    if (w.kin_q.size() != n || w.kin_q != y.head(n)) {
      w.kin_q = y.head(n);
      pinocchio::forwardKinematics(model, w.data, CRef(w.kin_q));
      const auto& f = pinocchio::updateFramePlacement(model, w.data, foot).translation();
      const auto& h = w.data.oMi[hip].translation();
      w.kin_hip << h[0], h[2];
      w.kin_foot << f[0], f[2];
    }
    hip_xz = w.kin_hip;
    foot_xz = w.kin_foot;
  }

  double leg_length(Work& w, const VectorXd& y) const {
    Eigen::Vector2d h, f;
    hip_and_foot(w, y, h, f);
    return std::hypot(f[0] - h[0], f[1] - h[1]);
  }

  // d/dt of the leg's length along v at y, by a central difference of the positions (phases.py's
  // leg_rate, to the same floating-point operations)
  double leg_rate(Work& w, const VectorXd& y) const {
    const VectorXd v = y.segment(n, n);
    const double h = RATE_STEP / std::max(1.0, v.cwiseAbs().maxCoeff());
    VectorXd up = y.head(2 * n), down = y.head(2 * n);
    up.head(n) = y.head(n) + h * v;
    down.head(n) = y.head(n) - h * v;
    return (leg_length(w, up) - leg_length(w, down)) / (2.0 * h);
  }

  double energy(Work& w, const VectorXd& y) const {
    const VectorXd q = y.head(n), v = y.tail(n);
    double total = pinocchio::computeKineticEnergy(model, w.data, CRef(q), CRef(v));
    total += pinocchio::computePotentialEnergy(model, w.data, CRef(q));
    for (const auto& s : springs) total += s.energy(q[s.index]);
    return total;
  }

  double guard(Work& w, int g, const VectorXd& y, double min_leg) const {
    Eigen::Vector2d h, f;
    switch (g) {
      case TOUCHDOWN: hip_and_foot(w, y, h, f); return f[1] - radius;
      case LIFTOFF: {
        // the solver's accepted point is its last right-hand side's (FSAL): that solve is kept
        if (w.stance_y.size() == y.size() && w.stance_y == y) return w.stance_lambda[1];
        Eigen::Vector2d lambda;
        stance(w, y, w.qdd, lambda);
        return lambda[1];
      }
      case TRUNK: return y[1];
      case HIP: hip_and_foot(w, y, h, f); return h[1];
      case COLLAPSE: return leg_length(w, y) - min_leg;
      case BOTTOM: return -y[n + 1];
      default: return y[n + 1];
    }
  }

  VectorXd embed(const VectorXd& x, double x0) const {
    VectorXd y = VectorXd::Zero(2 * n);
    for (size_t i = 0; i < section.size(); ++i) y[section[i]] = x[i];
    y[0] = x0;
    for (size_t j = 0; j < held.size(); ++j) y[held[j]] = rest[j];
    return y;
  }

  VectorXd project(const VectorXd& y) const {
    VectorXd x(section.size());
    for (size_t i = 0; i < section.size(); ++i) x[i] = y[section[i]];
    return x;
  }

  void reset_held(VectorXd& y) const {
    for (size_t j = 0; j < held.size(); ++j) {
      y[held[j]] = rest[j];
      y[n + held[j]] = 0.0;
    }
  }

  // The reset `reset` (a Reset) at y into y_plus; the impulse (N s) into `impulse` (zero but for
  // the impact).
  void apply_reset(Work& w, int reset, const VectorXd& y, VectorXd& y_plus, Eigen::Vector2d& impulse) const {
    impulse.setZero();
    if (reset == IMPACT) {
      impact(w, y, y_plus, impulse);
      return;
    }
    y_plus = y;
    if (reset == HELD) reset_held(y_plus);
  }
};

Work::Work(const Core& core, bool generated)
    : data(core.model),
      flight_data(core.has_flight_model ? core.flight_model : core.model),
      rhs(VectorXd::Zero(core.n + 2)),
      J6(pinocchio::Data::Matrix6x::Zero(6, core.n)) {
  if (generated && core.generated) {
    const auto& g = *core.generated;
    use_generated = true;
    gen_arg.resize(g.most(&GenFunction::sz_arg));
    gen_res.resize(g.most(&GenFunction::sz_res));
    gen_iw.resize(g.most(&GenFunction::sz_iw));
    gen_w.resize(g.most(&GenFunction::sz_w));
    gen_M.resize(core.n, core.n);
    gen_J.resize(2, core.n);
    gen_h.resize(core.n);
    gen_acc.resize(core.n);
  }
}

// --- exact derivatives (derivatives.py's formulas, held to them by tests/test_engines.py) ---
// Contact point kinematics on the chain: J_i its linear Jacobian column, w_i the world axis of
// joint i (zero for a prismatic joint); d2p/dq_i dq_j = w_m x J_M (m = min, M = max) and
// d3p/dq_i dq_j dq_k = [k < m] (w_k x w_m) x J_M + w_m x T_Mk.
struct Kinematics {
  Eigen::Matrix<double, 3, Eigen::Dynamic> jlin, axes;
  std::vector<Eigen::Vector3d> T;  // T[i * n + j]
  int n = 0;
  const Eigen::Vector3d& t(int i, int j) const { return T[i * n + j]; }
  Eigen::Vector3d u(int i, int j, int k) const {
    const int m = std::min(i, j), M = std::max(i, j);
    Eigen::Vector3d out = axes.col(m).cross(t(M, k));
    if (k < m) out += axes.col(k).cross(axes.col(m)).cross(jlin.col(M));
    return out;
  }
};

// `current`: the joint Jacobians of `q` are already in w.data (Core::stance has just run).
Kinematics contact_kinematics(const Core& c, Work& w, const VectorXd& q, bool current = false) {
  const int n = c.n;
  if (!current) {
    pinocchio::computeJointJacobians(c.model, w.data, CRef(q));
    pinocchio::updateFramePlacements(c.model, w.data);
  }
  pinocchio::Data::Matrix6x J6 = pinocchio::Data::Matrix6x::Zero(6, n);
  Kinematics k;
  k.n = n;
  pinocchio::getFrameJacobian(c.model, w.data, c.contact, pinocchio::LOCAL_WORLD_ALIGNED, J6);
  k.jlin = J6.topRows(3);
  J6.setZero();
  pinocchio::getFrameJacobian(c.model, w.data, c.contact, pinocchio::WORLD, J6);
  k.axes = J6.bottomRows(3);
  k.T.resize(n * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) k.T[i * n + j] = k.axes.col(std::min(i, j)).cross(k.jlin.col(std::max(i, j)));
  return k;
}

MatrixXd spring_jacobian(const Core& c, const VectorXd& q) {
  MatrixXd out = MatrixXd::Zero(c.n, c.n);
  for (const auto& s : c.springs) out(s.index, s.index) = s.dforce(q[s.index]);
  return out;
}

// d RNEA(q, v, a)/dq and /dv.
std::pair<MatrixXd, MatrixXd> rnea_derivatives(const Core& c, Work& w, const VectorXd& q, const VectorXd& v,
                                               const VectorXd& a) {
  MatrixXd dq = MatrixXd::Zero(c.n, c.n), dv = MatrixXd::Zero(c.n, c.n), da = MatrixXd::Zero(c.n, c.n);
  pinocchio::computeRNEADerivatives(c.model, w.data, CRef(q), CRef(v), CRef(a), dq, dv, da);
  return {dq, dv};
}

// The generated ABA's Jacobians on the locked model into w.gen_fdq, w.gen_fdv, w.gen_fdt (d a/d q_f,
// d a/d v_f, d a/d tau_f; flight_flow has just filled w.qf, w.vf, w.tauf), and the springs'
// d tau/d q (diagonal) at yy.
MatrixXd generated_flight_terms(const Core& c, Work& w, const VectorXd& yy) {
  const int nf = (int)c.free_.size();
  w.gen_fdq.resize(nf, nf);
  w.gen_fdv.resize(nf, nf);
  w.gen_fdt.resize(nf, nf);
  const double* in[3] = {w.qf.data(), w.vf.data(), w.tauf.data()};
  double* out[3] = {w.gen_fdq.data(), w.gen_fdv.data(), w.gen_fdt.data()};
  Core::call(c.generated->flight_jac, w, in, 3, out, 3);
  return spring_jacobian(c, yy.head(c.n));
}

// The flight Jacobian from the generated ABA Jacobians on the locked model (flight_flow has just
// filled w.qf, w.vf, w.tauf): d qdd_f/d q_f = da/dq + da/dtau dtau/dq.
MatrixXd generated_flight_jacobian(const Core& c, Work& w, const VectorXd& yy) {
  const int n = c.n, nf = (int)c.free_.size();
  const MatrixXd ds = generated_flight_terms(c, w, yy);
  const MatrixXd &dq = w.gen_fdq, &dv = w.gen_fdv, &dt = w.gen_fdt;
  MatrixXd J = MatrixXd::Zero(2 * n, 2 * n);
  for (int a = 0; a < nf; ++a) {
    J(c.free_[a], n + c.free_[a]) = 1.0;
    for (int b = 0; b < nf; ++b) {
      double spring = 0.0;
      for (int k = 0; k < nf; ++k) spring += dt(a, k) * ds(c.free_[k], c.free_[b]);
      J(n + c.free_[a], c.free_[b]) = dq(a, b) + spring;
      J(n + c.free_[a], n + c.free_[b]) = dv(a, b);
    }
  }
  return J;
}

// d f/dy of the flight flow [v (held: 0); qdd] (2n x 2n); the held joints' columns are zero.
// The flow itself goes to `f` (it does not depend on the held joints' coordinates).
MatrixXd flight_jacobian(const Core& c, Work& w, const VectorXd& y, VectorXd& f) {
  const int n = c.n, nf = (int)c.free_.size();
  VectorXd yy = y;
  for (size_t j = 0; j < c.held.size(); ++j) yy[c.held[j]] = c.rest[j];
  c.flight_flow(w, yy, f);
  if (w.use_generated && c.generated_flight && c.has_flight_model) return generated_flight_jacobian(c, w, yy);
  const VectorXd q = yy.head(n), v = yy.tail(n), qdd = f.tail(n);
  auto [dq, dv] = rnea_derivatives(c, w, q, v, qdd);
  dq -= spring_jacobian(c, q);
  const MatrixXd& M = c.mass_matrix(w, q);
  MatrixXd Mf(nf, nf), rhs(nf, 2 * n);
  for (int a = 0; a < nf; ++a) {
    for (int b = 0; b < nf; ++b) Mf(a, b) = M(c.free_[a], c.free_[b]);
    rhs.row(a).head(n) = dq.row(c.free_[a]);
    rhs.row(a).tail(n) = dv.row(c.free_[a]);
  }
  const MatrixXd sol = Mf.partialPivLu().solve(rhs);
  MatrixXd out = MatrixXd::Zero(2 * n, 2 * n);
  for (int a = 0; a < nf; ++a) {
    out(c.free_[a], n + c.free_[a]) = 1.0;
    out.row(n + c.free_[a]) = -sol.row(a);
  }
  for (int i : c.held) out.col(i).setZero();
  return out;
}

// Stance, the differentiated KKT system: K d[qdd; mu]/dy = rhs (rhs: (n + 2) x 2n, into w.dkkt;
// mu = -lambda), with K the stance's KKT matrix, left factored in w.kkt; and the accelerations.
void stance_jacobian_rhs(const Core& c, Work& w, const VectorXd& y, VectorXd& qdd) {
  const int n = c.n;
  Eigen::Vector2d lam;
  c.stance(w, y, qdd, lam);  // leaves the KKT system factored in w.kkt, the Jacobians in w.data
  MatrixXd& rhs = w.dkkt;
  const VectorXd q = y.head(n), v = y.tail(n);
  if (w.use_generated) {
    // d/dy of M qdd + J^T mu = tau - h, J qdd = -a (mu = -lambda) with the generated tensors
    MatrixXd &dM = w.gen_dM, &dhq = w.gen_dhq, &dhv = w.gen_dhv, &dJ = w.gen_dJ, &daq = w.gen_daq, &dav = w.gen_dav;
    dM.resize(n * n, n);
    dhq.resize(n, n);
    dhv.resize(n, n);
    dJ.resize(2 * n, n);
    daq.resize(2, n);
    dav.resize(2, n);
    const double* in[2] = {y.data(), y.data() + n};
    double* out[6] = {dM.data(), dhq.data(), dhv.data(), dJ.data(), daq.data(), dav.data()};
    Core::call(c.generated->terms_jac, w, in, 2, out, 6);
    const MatrixXd ds = spring_jacobian(c, q);
    const Eigen::Vector2d mu = -lam;
    rhs.resize(n + 2, 2 * n);
    for (int k = 0; k < n; ++k) {
      const Eigen::Map<const MatrixXd> Mk(dM.col(k).data(), n, n), Jk(dJ.col(k).data(), 2, n);
      rhs.col(k).head(n) = ds.col(k) - dhq.col(k) - Mk.lazyProduct(qdd) - Jk.transpose().lazyProduct(mu);
      rhs.col(k).tail(2) = -daq.col(k) - Jk.lazyProduct(qdd);
      rhs.col(n + k).head(n) = -dhv.col(k);
      rhs.col(n + k).tail(2) = -dav.col(k);
    }
    return;
  }
  const Kinematics k = contact_kinematics(c, w, q, true);
  auto [dq, dv] = rnea_derivatives(c, w, q, v, qdd);
  static const int rows[2] = {0, 2};
  rhs.setZero(n + 2, 2 * n);
  const MatrixXd ds = spring_jacobian(c, q);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double g_lam = k.t(i, j)[0] * lam[0] + k.t(i, j)[2] * lam[1];
      rhs(i, j) = -(dq(i, j) - g_lam - ds(i, j));
      rhs(i, n + j) = -dv(i, j);
    }
  for (int kk = 0; kk < n; ++kk) {
    Eigen::Vector3d cq = Eigen::Vector3d::Zero(), cv = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) {
      cq += k.t(i, kk) * qdd[i];
      for (int j = 0; j < n; ++j) cq += k.u(i, j, kk) * (v[i] * v[j]);
      cv += k.t(kk, i) * v[i];
    }
    for (int cc = 0; cc < 2; ++cc) {
      rhs(n + cc, kk) = -cq[rows[cc]];
      rhs(n + cc, n + kk) = -2.0 * cv[rows[cc]];
    }
  }
}

// Stance: d qdd/dy (n x 2n) and d lambda/dy (2 x 2n), and the accelerations themselves.
void stance_jacobians(const Core& c, Work& w, const VectorXd& y, MatrixXd& dqdd, MatrixXd& dlam, VectorXd& qdd) {
  const int n = c.n;
  stance_jacobian_rhs(c, w, y, qdd);
  w.kkt.solve_in_place(w.dkkt);
  dqdd = w.dkkt.topRows(n);
  dlam = -w.dkkt.bottomRows(2);
}

MatrixXd stance_jacobian(const Core& c, Work& w, const VectorXd& y, VectorXd& f) {
  const int n = c.n;
  MatrixXd dqdd, dlam;
  VectorXd qdd;
  stance_jacobians(c, w, y, dqdd, dlam, qdd);
  f.resize(2 * n);
  f.head(n) = y.tail(n);
  f.tail(n) = qdd;
  MatrixXd out = MatrixXd::Zero(2 * n, 2 * n);
  out.topRightCorner(n, n).setIdentity();
  out.bottomRows(n) = dqdd;
  return out;
}

// d f/dy of the phase's flow; the flow goes to `f`.
MatrixXd flow_jacobian(const Core& c, Work& w, Mode mode, const VectorXd& y, VectorXd& f) {
  return mode == STANCE ? stance_jacobian(c, w, y, f) : flight_jacobian(c, w, y, f);
}

// The variational equations' right-hand side: f(y) into f and (df/dy) Y into dY (Y, dY: 2n x cols,
// row-major). In stance the differentiated KKT system is solved for (d rhs/dy) Y, cols columns
// instead of 2n.
template <class In, class Out>
void flow_sensitivity(const Core& c, Work& w, Mode mode, const VectorXd& y, const In& Y, VectorXd& f, Out& dY) {
  const int n = c.n;
  if (mode == FLIGHT && !(w.use_generated && c.generated_flight && c.has_flight_model)) {
    const MatrixXd jac = flight_jacobian(c, w, y, f);
    dY.noalias() = jac.lazyProduct(Y);
    return;
  }
  if (mode == FLIGHT) {
    // Only the free joints' rows are nonzero: d q_f/dt = v_f and d v_f/dt = (da/dq + da/dtau
    // dtau/dq) Y_q + da/dv Y_v, from the generated ABA Jacobians on the locked model (the springs'
    // dtau/dq is diagonal).
    const int nf = (int)c.free_.size();
    w.flight_y = y;
    for (size_t j = 0; j < c.held.size(); ++j) w.flight_y[c.held[j]] = c.rest[j];
    c.flight_flow(w, w.flight_y, f);
    const MatrixXd ds = generated_flight_terms(c, w, w.flight_y);
    const MatrixXd &dq = w.gen_fdq, &dv = w.gen_fdv, &dt = w.gen_fdt;
    dY.setZero();
    for (int a = 0; a < nf; ++a) {
      const int ia = c.free_[a];
      dY.row(ia) = Y.row(n + ia);
      for (int b = 0; b < nf; ++b) {
        const int ib = c.free_[b];
        dY.row(n + ia) += (dq(a, b) + dt(a, b) * ds(ib, ib)) * Y.row(ib) + dv(a, b) * Y.row(n + ib);
      }
    }
    return;
  }
  stance_jacobian_rhs(c, w, y, w.qdd);
  f.resize(2 * n);
  f.head(n) = y.tail(n);
  f.tail(n) = w.qdd;
  w.dkkt_y.noalias() = w.dkkt.lazyProduct(Y);
  w.kkt.solve_in_place(w.dkkt_y);
  dY.topRows(n) = Y.bottomRows(n);
  dY.bottomRows(n) = w.dkkt_y.topRows(n);
}

// The largest difference, relative to the larger magnitude (at least 1), between the generated
// and the direct stance accelerations, ground forces and flight accelerations, and the stance and
// flight flow Jacobians, at the rows of Y.
double Core::check_generated(const MatrixXd& Y) const {
  if (!generated) throw std::invalid_argument("compiled core: no generated code loaded");
  Work direct(*this, false), gen(*this);
  double worst = 0.0;
  auto compare = [&](const MatrixXd& a, const MatrixXd& b) {
    for (long i = 0; i < a.size(); ++i)
      worst = std::max(worst, std::abs(a.data()[i] - b.data()[i]) /
                                  std::max({1.0, std::abs(a.data()[i]), std::abs(b.data()[i])}));
  };
  for (long i = 0; i < Y.rows(); ++i) {
    const VectorXd y = Y.row(i).transpose();
    VectorXd qa, qb, fa, fb;
    Eigen::Vector2d la, lb;
    stance(direct, y, qa, la);
    stance(gen, y, qb, lb);
    compare(qa, qb);
    compare(la, lb);
    flight_flow(direct, y, fa);
    flight_flow(gen, y, fb);
    compare(fa, fb);
    for (Mode mode : {STANCE, FLIGHT}) compare(flow_jacobian(*this, direct, mode, y, fa), flow_jacobian(*this, gen, mode, y, fb));
  }
  return worst;
}

// d y+/d y- of the touchdown impact (2n x 2n).
MatrixXd impact_jacobian(const Core& c, Work& w, const VectorXd& y) {
  const int n = c.n;
  VectorXd y_plus;
  Eigen::Vector2d Lam;
  c.impact(w, y, y_plus, Lam);  // leaves the KKT system factored in w.kkt
  const MatrixXd M = w.kkt.M;
  const VectorXd q = y.head(n), v = y.tail(n), v_plus = y_plus.tail(n), zero = VectorXd::Zero(n);
  const Kinematics k = contact_kinematics(c, w, q);
  const MatrixXd dq_w = rnea_derivatives(c, w, q, zero, v - v_plus).first;
  const MatrixXd dq_g = rnea_derivatives(c, w, q, zero, zero).first;
  MatrixXd rhs = MatrixXd::Zero(n + 2, 2 * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) rhs(i, j) = dq_w(i, j) - dq_g(i, j) + k.t(i, j)[0] * Lam[0] + k.t(i, j)[2] * Lam[1];
  rhs.topRightCorner(n, n) = M;
  for (int j = 0; j < n; ++j) {
    double bx = 0.0, bz = 0.0;
    for (int i = 0; i < n; ++i) {
      bx += k.t(i, j)[0] * v_plus[i];
      bz += k.t(i, j)[2] * v_plus[i];
    }
    rhs(n, j) = -bx;
    rhs(n + 1, j) = -bz;
  }
  const MatrixXd sol = w.kkt.solve(rhs);
  MatrixXd out = MatrixXd::Zero(2 * n, 2 * n);
  out.topLeftCorner(n, n).setIdentity();
  out.bottomRows(n) = sol.topRows(n);
  return out;
}

VectorXd touchdown_gradient(const Core& c, Work& w, const VectorXd& y) {
  const int n = c.n;
  const VectorXd q = y.head(n);
  pinocchio::computeJointJacobians(c.model, w.data, CRef(q));
  pinocchio::updateFramePlacements(c.model, w.data);
  pinocchio::Data::Matrix6x J6 = pinocchio::Data::Matrix6x::Zero(6, n);
  pinocchio::getFrameJacobian(c.model, w.data, c.foot, pinocchio::LOCAL_WORLD_ALIGNED, J6);
  VectorXd out = VectorXd::Zero(2 * n);
  out.head(n) = J6.row(2).transpose();
  return out;
}

VectorXd liftoff_gradient(const Core& c, Work& w, const VectorXd& y) {
  MatrixXd dqdd, dlam;
  VectorXd qdd;
  stance_jacobians(c, w, y, dqdd, dlam, qdd);
  return dlam.row(1).transpose();
}

// The reset `reset` at y_minus: the state after it into `y` and its Jacobian dy+/dy-.
MatrixXd reset_jacobian(const Core& c, Work& w, int reset, const VectorXd& y_minus, VectorXd& y) {
  Eigen::Vector2d impulse;
  c.apply_reset(w, reset, y_minus, y, impulse);
  if (reset == IMPACT) return impact_jacobian(c, w, y_minus);
  MatrixXd DR = MatrixXd::Identity(y_minus.size(), y_minus.size());
  if (reset == HELD)
    for (int i : c.held) {
      DR(i, i) = 0.0;
      DR(c.n + i, c.n + i) = 0.0;
    }
  return DR;
}

// dg/dy of a guard that leads on (a transition): exact for each.
VectorXd guard_gradient(const Core& c, Work& w, int guard, const VectorXd& y) {
  switch (guard) {
    case TOUCHDOWN: return touchdown_gradient(c, w, y);
    case LIFTOFF: return liftoff_gradient(c, w, y);
    case APEX:
    case BOTTOM: {
      VectorXd g = VectorXd::Zero(y.size());
      g[c.n + 1] = guard == APEX ? 1.0 : -1.0;
      return g;
    }
    default: throw std::invalid_argument("compiled core: a transition at a guard without a gradient");
  }
}

// --- DOP853 as scipy.integrate.solve_ivp runs it ---------------------------------------------

struct PhaseOut {
  int end = HIT;
  int exit = -1;  // position of the guard hit in the phase's exits
  double t = 0.0;
  VectorXd y;
  long calls = 0;
  double min_leg = INF;  // stance: over the solver's points and the leg's located minima (table_walk.py's)
  // recorded runs: the solver's points and each step's dense output (Dop853DenseOutput's t_old,
  // t, y_old and F, 7 rows a step)
  bool recorded = false;
  std::vector<double> ts, step_t_old, step_t;
  std::vector<VectorXd> step_y_old;
  std::vector<VectorXd> step_F;
};

// One phase by solve_ivp's loop: steps, the guards at each accepted point, the earliest root of
// a guard crossed going down located on the dense output; hybrid.py's `run` on top.
// `flow` is the phase's right-hand side on the integrated vector z, whose first `size` entries
// are the state y (the guards see those): z = y for a simulation, z = [y, vec(Y)] for the
// variational equations.
template <class Flow>
PhaseOut integrate_with(const Core& core, Work& w, int phase, double t0, const VectorXd& y0, double max_time,
                        double rtol, double atol, long max_calls, double min_leg, int size, Flow&& flow,
                        bool record = false) {
  const PhaseTable& table = core.phases[phase];
  PhaseOut out;
  out.recorded = record;
  if (record) out.ts.push_back(t0);
  long calls = 0;
  auto fun = [&](double t, const VectorXd& z, VectorXd& dz) {
    if (++calls > max_calls) throw WorkLimit{};
    flow(t, z, dz);
  };
  const int ng = (int)table.guards.size();
  const bool stance = table.mode == STANCE && size == (int)y0.size();
  auto guard = [&](int g, const VectorXd& z) {
    return size == (int)z.size() ? core.guard(w, g, z, min_leg) : core.guard(w, g, z.head(size), min_leg);
  };
  try {
    Dop853<decltype(fun)> solver(fun, t0, y0, t0 + max_time, rtol, atol);
    std::vector<double> g(ng), g_new(ng);
    for (int i = 0; i < ng; ++i) g[i] = guard(table.guards[i], y0);
    if (stance) out.min_leg = core.leg_length(w, y0);
    // the leg collapse's guard has its minima watched (phase_solver.py's loop): its rate rising
    // through 0 located on the dense output, the guard fired at its crossing before a negative one
    int watch = -1;
    for (int i = 0; i < ng; ++i)
      if (table.guards[i] == COLLAPSE) watch = i;
    auto rate = [&](const VectorXd& z) {
      return size == (int)z.size() ? core.leg_rate(w, z) : core.leg_rate(w, z.head(size));
    };
    double rate_old = watch >= 0 ? rate(y0) : 0.0;
    while (true) {
      if (!solver.step()) {
        out.end = FAILED;
        out.t = t0;
        out.y = y0;
        out.calls = calls;
        return out;
      }
      for (int i = 0; i < ng; ++i) g_new[i] = guard(table.guards[i], solver.y);
      int first = -1;
      double root = 0.0;
      bool dense = false;
      if (record) {  // solve_ivp(dense_output=True): a dense output every step
        solver.dense_output();
        dense = true;
        out.step_t_old.push_back(solver.t_old);
        out.step_t.push_back(solver.t);
        out.step_y_old.push_back(solver.y_old);
        out.step_F.push_back(solver.dense_F());
      }
      for (int i = 0; i < ng; ++i) {
        if (!(g[i] >= 0 && g_new[i] <= 0)) continue;
        if (!dense) {
          solver.dense_output();
          dense = true;
        }
        const int gi = table.guards[i];
        const double r = brentq(
            [&](double tt) { return guard(gi, solver.sol(tt)); }, solver.t_old, solver.t);
        if (first < 0 || r < root) {
          first = i;
          root = r;
        }
      }
      if (watch >= 0) {
        const double rate_new = rate(solver.y);
        if (rate_old <= 0 && rate_new >= 0) {
          if (!dense) {
            solver.dense_output();
            dense = true;
          }
          const double at = brentq([&](double tt) { return rate(solver.sol(tt)); }, solver.t_old, solver.t);
          if (first < 0 || at < root) {  // solve_ivp keeps the events before its terminal one
            const VectorXd z_min = solver.sol(at);
            if (stance) out.min_leg = std::min(out.min_leg, core.leg_length(w, z_min));
            const int gi = table.guards[watch];
            if (guard(gi, z_min) < 0.0 && g[watch] >= 0.0) {
              first = watch;
              root = brentq([&](double tt) { return guard(gi, solver.sol(tt)); }, solver.t_old, at);
            }
          }
        }
        rate_old = rate_new;
      }
      if (first >= 0) {
        out.t = root;
        out.y = solver.sol(root);
        if (record) out.ts.push_back(root);
        out.exit = first;
        out.end = all_finite(out.y.head(size)) ? HIT : NOT_FINITE_HIT;
        if (stance) out.min_leg = std::min(out.min_leg, core.leg_length(w, out.y));
        out.calls = calls;
        return out;
      }
      if (stance) out.min_leg = std::min(out.min_leg, core.leg_length(w, solver.y));
      if (record) out.ts.push_back(solver.t);
      g = g_new;
      if (solver.finished) {
        out.end = TIMEOUT;
        out.t = solver.t;
        out.y = solver.y;
        out.calls = calls;
        return out;
      }
    }
  } catch (const WorkLimit&) {
    out.end = WORK_LIMIT;
    out.t = t0;
    out.y = y0;
    out.calls = calls;
    return out;
  }
}

PhaseOut integrate(const Core& core, Work& w, int phase, double t0, const VectorXd& y0, double max_time,
                   double rtol, double atol, long max_calls, double min_leg, bool record) {
  const Mode mode = core.phases[phase].mode;
  return integrate_with(
      core, w, phase, t0, y0, max_time, rtol, atol, max_calls, min_leg, (int)y0.size(),
      [&](double, const VectorXd& y, VectorXd& dy) { core.flow(w, mode, y, dy); }, record);
}

// The result of a simulation, in arrays (hopper_pin/engine/compiled.py builds today's types from
// it). Events in the order they happen (per step those of its exits: touchdown, liftoff, apex; a
// run stopped at an event or a fall keeps those already reached), complete steps apart.
struct Result {
  MatrixXd apexes;  // (steps done + 1, section size)
  Eigen::VectorXi event_kind;  // 0 touchdown, 1 liftoff, 2 apex, 3 bottom (a part's end only)
  VectorXd event_t;
  MatrixXd event_before, event_after;  // (events, 2n)
  MatrixXd event_energy;  // (events, 2): before, after
  MatrixXd impulse;  // (events, 2): touchdown's impulse (N s), zero for the others
  VectorXd step_start, min_leg;  // (steps done): time of the step's first apex, min leg length
  double part_min_leg = INF;  // min leg length in stance in the last step (since the start if it stopped)
  VectorXd end_y;  // the state where the run ended (after the last event's reset) and its time
  double end_t = 0.0;
  int fall_kind = -1;  // -1 none; PhaseEnd (with fall_phase) or StepFall
  int fall_phase = -1;
  int fall_exit = -1;
  double fall_t = 0.0;
  VectorXd fall_y;
  long nfev = 0;
  // recorded runs: one segment per phase integrated (not one that hit the work limit)
  std::vector<int> seg_phase;  // 0 flight, 1 stance (hybrid.FLIGHT, STANCE)
  std::vector<VectorXd> seg_ts, seg_t_old, seg_t;
  std::vector<MatrixXd> seg_y_old, seg_F;  // (steps, 2n), (steps, 7 * 2n)
};

template <class Row>
MatrixXd stack(const std::vector<Row>& rows, int cols) {
  MatrixXd out(rows.size(), cols);
  for (size_t i = 0; i < rows.size(); ++i) out.row(i) = rows[i].transpose();
  return out;
}

// This thread's Work for `core`, kept from call to call (building Pinocchio's Data costs as much as
// a few right-hand sides); what it caches is keyed by exact states, so reuse changes no result.
Work& thread_work(const Core& core) {
  thread_local std::unique_ptr<Work> work;
  thread_local std::uint64_t key = 0;
  if (!work || key != core.id) {
    work.reset();
    work = std::make_unique<Work>(core);
    key = core.id;
  }
  return *work;
}

// Steps walked through the phase table: with `start_phase` -1 from the section (phase 0, after the
// checks at the apex) at the full state `y_start`, or where that is empty at the apex `x` (at
// x = x0); with `start_phase` >= 0 from that phase at `y_start`; time starts at `t_start`. Each
// exit applies its reset and records its event, a fall ends the run. With `stop_event` >= 0 the
// run stops just after that event (a controller acts there), the part's min leg length since its
// start kept.
Result simulate(const Core& core, const VectorXd& x, int steps, double rtol, double atol, double max_time,
                long max_calls, double min_leg, double x0, bool record = false, int start_phase = -1,
                int stop_event = -1, const VectorXd& y_start = VectorXd(), double t_start = 0.0) {
  Work& w = thread_work(core);
  Result r;
  const int n2 = 2 * core.n;
  std::vector<VectorXd> apexes{x}, before, after;
  std::vector<int> kinds;
  std::vector<double> times, starts, legs;
  std::vector<Eigen::Vector2d> energies, impulses;
  auto event = [&](int kind, double t, const VectorXd& y0, const VectorXd& y1, const Eigen::Vector2d& impulse) {
    kinds.push_back(kind);
    times.push_back(t);
    before.push_back(y0);
    after.push_back(y1);
    energies.push_back(Eigen::Vector2d(core.energy(w, y0), core.energy(w, y1)));
    impulses.push_back(impulse);
  };
  VectorXd y = y_start.size() ? y_start : core.embed(x, x0);
  double t = t_start;
  int phase = std::max(start_phase, 0);
  auto fell = [&](int kind, int at, int exit, double tf, const VectorXd& yf) {
    r.fall_kind = kind;
    r.fall_phase = at;
    r.fall_exit = exit;
    r.fall_t = tf;
    r.fall_y = yf;
  };
  auto run = [&](int at, double t0, const VectorXd& y0) -> PhaseOut {
    PhaseOut out = integrate(core, w, at, t0, y0, max_time, rtol, atol, max_calls, min_leg, record);
    r.nfev += out.calls;
    if (record && out.end != WORK_LIMIT) {
      auto vec = [](const std::vector<double>& v) { return VectorXd(Eigen::Map<const VectorXd>(v.data(), v.size())); };
      r.seg_phase.push_back(core.phases[at].mode == STANCE ? 1 : 0);
      r.seg_ts.push_back(vec(out.ts));
      r.seg_t_old.push_back(vec(out.step_t_old));
      r.seg_t.push_back(vec(out.step_t));
      r.seg_y_old.push_back(stack(out.step_y_old, n2));
      r.seg_F.push_back(stack(out.step_F, 7 * n2));
    }
    if (out.end != HIT || core.phases[at].next[out.exit] == TO_FALL) fell(out.end, at, out.exit, out.t, out.y);
    return out;
  };
  bool stopped = false, at_section = start_phase < 0;
  for (int k = 0; k < steps && r.fall_kind < 0 && !stopped; ++k) {
    const double start = t;
    double step_min_leg = INF;
    if (at_section) {
      if (!all_finite(y)) {
        fell(NOT_FINITE_APEX, 0, -1, t, y);
        break;
      }
      if (core.guard(w, core.phases[0].guards[0], y, min_leg) <= 0.0) {
        fell(FOOT_BELOW_APEX, 0, -1, t, y);
        break;
      }
    }
    while (true) {
      const PhaseOut out = run(phase, t, y);
      const PhaseTable& p = core.phases[phase];
      if (r.fall_kind < 0 && p.mode == STANCE) step_min_leg = std::min(step_min_leg, out.min_leg);
      r.part_min_leg = step_min_leg;  // over the stance phases done (as the Python path counts)
      if (r.fall_kind >= 0) break;
      const int e = out.exit;
      VectorXd y_after;
      Eigen::Vector2d impulse;
      core.apply_reset(w, p.resets[e], out.y, y_after, impulse);
      event(p.events[e], out.t, out.y, y_after, impulse);
      t = out.t;
      y = y_after;
      stopped = p.events[e] == stop_event;
      if (p.next[e] == TO_SECTION) {
        phase = 0;
        at_section = true;
        starts.push_back(start);
        legs.push_back(step_min_leg);
        apexes.push_back(core.project(y));
        break;
      }
      if (stopped) break;
      phase = p.next[e];
    }
  }
  r.apexes = stack(apexes, (int)x.size());
  r.event_kind = Eigen::Map<Eigen::VectorXi>(kinds.data(), kinds.size());
  r.event_t = Eigen::Map<VectorXd>(times.data(), times.size());
  r.event_before = stack(before, n2);
  r.event_after = stack(after, n2);
  r.event_energy = stack(energies, 2);
  r.impulse = stack(impulses, 2);
  r.step_start = Eigen::Map<VectorXd>(starts.data(), starts.size());
  r.min_leg = Eigen::Map<VectorXd>(legs.data(), legs.size());
  r.end_y = y;
  r.end_t = t;
  return r;
}

// --- the variational equations (variational.py's method) ---------------------------------
// z = [y, vec(Y)] with Y = dy/d[x, p] (2n x cols, row-major): dY/dt = (df/dy) Y (+ df/dp in the
// parameter columns); Y+ = S Y- at each event with the saltation matrix of its guard and reset.
// A parameter's explicit partials are difference formulas over its perturbed models' cores.
struct Perturbation {
  std::vector<const Core*> cores;
  std::vector<double> weights;
  double h;
};

struct VarResult {
  MatrixXd matrix;  // DP (section x section)
  MatrixXd parameter_jacobian;  // dP/dp (section x parameters)
  VectorXd apex;
  int fall_kind = -1, fall_phase = -1, fall_exit = -1;
  double fall_t = 0.0;
  VectorXd fall_y;
  long nfev = 0;
};

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

VarResult variational(const Core& core, const VectorXd& x, int steps, double rtol, double atol, double max_time,
                      long max_calls, double min_leg, const std::vector<Perturbation>& around) {
  Work w(core);
  std::vector<std::vector<Work>> works;
  for (const auto& p : around) {
    works.emplace_back();
    for (const Core* c : p.cores) works.back().emplace_back(*c);
  }
  const int n = core.n, size = 2 * n, m = (int)core.section.size(), np = (int)around.size(), cols = m + np;
  VarResult r;
  // (size x np): sum_i w_i pick(core_i, work_i) / h for each parameter
  auto d_dp = [&](auto&& pick) {
    MatrixXd out = MatrixXd::Zero(size, np);
    for (int k = 0; k < np; ++k) {
      const auto& p = around[k];
      for (size_t i = 0; i < p.cores.size(); ++i) out.col(k) += p.weights[i] * pick(*p.cores[i], works[k][i]);
      out.col(k) /= p.h;
    }
    return out;
  };
  VectorXd y = core.embed(x, 0.0);
  RowMatrix Y = RowMatrix::Zero(size, cols);
  for (int i = 0; i < m; ++i) Y(core.section[i], i) = 1.0;
  if (np) Y.rightCols(np) = d_dp([&](const Core& c, Work&) { return c.embed(x, 0.0); });
  double t = 0.0;
  for (int k = 0; k < steps; ++k) {
    for (int phase = 0;;) {
      const PhaseTable& p = core.phases[phase];
      const Mode mode = p.mode;
      VectorXd z(size + size * cols);
      z.head(size) = y;
      Eigen::Map<RowMatrix>(z.data() + size, size, cols) = Y;
      VectorXd yy(size), f(size);
      auto rhs = [&](double, const VectorXd& zz, VectorXd& dz) {
        yy = zz.head(size);
        Eigen::Map<const RowMatrix> YY(zz.data() + size, size, cols);
        dz.resize(zz.size());
        Eigen::Map<RowMatrix> dY(dz.data() + size, size, cols);
        flow_sensitivity(core, w, mode, yy, YY, f, dY);
        dz.head(size) = f;
        if (np) dY.rightCols(np) += d_dp([&](const Core& c, Work& cw) {
          VectorXd fc;
          c.flow(cw, mode, yy, fc);
          return fc;
        });
      };
      const PhaseOut out = integrate_with(core, w, phase, t, z, max_time, rtol, atol, max_calls, min_leg, size, rhs);
      r.nfev += out.calls;
      if (out.end != HIT || p.next[out.exit] == TO_FALL) {
        r.fall_kind = out.end;
        r.fall_phase = phase;
        r.fall_exit = out.exit;
        r.fall_t = out.t;
        r.fall_y = out.y.head(size);
        return r;
      }
      const int reset = p.resets[out.exit], guard = p.guards[out.exit], next = p.next[out.exit];
      t = out.t;
      const VectorXd y_minus = out.y.head(size);
      const RowMatrix Y_minus = Eigen::Map<const RowMatrix>(out.y.data() + size, size, cols);
      VectorXd f_minus, f_plus = VectorXd::Zero(size);
      core.flow(w, mode, y_minus, f_minus);
      const MatrixXd DR = reset_jacobian(core, w, reset, y_minus, y);
      if (next != TO_SECTION) core.flow(w, core.phases[next].mode, y, f_plus);
      const VectorXd grad = guard_gradient(core, w, guard, y_minus);
      const VectorXd jump = f_plus - DR * f_minus;
      const double speed = grad.dot(f_minus);
      const MatrixXd S = DR + jump * grad.transpose() / speed;
      Y = S * Y_minus;
      // the reset and the guard depend on the parameters too; the section's (the apex, no reset) do
      // not, as set_phases's tables have them
      if (np && next != TO_SECTION) {
        const MatrixXd reset_p = d_dp([&](const Core& c, Work& cw) {
          VectorXd yp;
          Eigen::Vector2d impulse;
          c.apply_reset(cw, reset, y_minus, yp, impulse);
          return yp;
        });
        const MatrixXd guard_p = d_dp([&](const Core& c, Work& cw) {
          return VectorXd::Constant(size, c.guard(cw, guard, y_minus, min_leg));
        });
        Y.rightCols(np) += reset_p + jump * guard_p.row(0) / speed;
      }
      if (next == TO_SECTION) break;
      phase = next;
    }
  }
  MatrixXd DY(m, cols);
  for (int i = 0; i < m; ++i) DY.row(i) = Y.row(core.section[i]);
  r.matrix = DY.leftCols(m);
  r.parameter_jacobian = DY.rightCols(np);
  r.apex = core.project(y);
  return r;
}

// Many return maps at once (rows of X), on `threads` threads without the GIL: the apex reached
// after `steps` steps, or a row of NaN where the point falls.
std::tuple<MatrixXd, Eigen::VectorXi> apex_batch(const Core& core, const MatrixXd& X, int steps, double rtol,
                                                 double atol, double max_time, long max_calls, double min_leg,
                                                 int threads) {
  const int m = (int)X.rows();
  MatrixXd out(m, X.cols());
  Eigen::VectorXi nfev(m);
  auto work = [&](int begin, int end) {
    for (int i = begin; i < end; ++i) {
      const Result r = simulate(core, X.row(i).transpose(), steps, rtol, atol, max_time, max_calls, min_leg, 0.0);
      nfev[i] = (int)r.nfev;
      if (r.fall_kind >= 0)
        out.row(i).setConstant(std::numeric_limits<double>::quiet_NaN());
      else
        out.row(i) = r.apexes.row(r.apexes.rows() - 1);
    }
  };
  threads = std::max(1, std::min(threads, m));
  if (threads == 1) {
    work(0, m);
  } else {
    std::vector<std::thread> pool;
    std::vector<std::exception_ptr> errors(threads);
    for (int k = 0; k < threads; ++k) {
      const int begin = (int)((long)m * k / threads), end = (int)((long)m * (k + 1) / threads);
      pool.emplace_back([&, k, begin, end] {
        try {
          work(begin, end);
        } catch (...) {
          errors[k] = std::current_exception();
        }
      });
    }
    for (auto& th : pool) th.join();
    for (auto& e : errors)
      if (e) std::rethrow_exception(e);
  }
  return {out, nfev};
}

}  // namespace hopper

NB_MODULE(_core, m) {
  using namespace hopper;
  m.doc() = "hopper-pin's compiled core: the hybrid return map on Pinocchio's C++ API";
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  m.attr("SOURCE_SHA256") = HOPPER_CORE_SOURCE;
  hopper::body::register_body(m);
  m.attr("EIGEN_VERSION") = std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                            "." + std::to_string(EIGEN_MINOR_VERSION);
  // The codes of the core's inputs and results, by the names the Python side uses for them.
  nb::dict laws, events, ends, guards, modes, resets, next;
  laws["linear"] = int(LINEAR);
  laws["cubic"] = int(CUBIC);
  laws["exponential"] = int(EXPONENTIAL);
  events["touchdown"] = int(EV_TOUCHDOWN);
  events["liftoff"] = int(EV_LIFTOFF);
  events["apex"] = int(EV_APEX);
  events["bottom"] = int(EV_BOTTOM);
  ends["exit"] = int(HIT);
  ends["timeout"] = int(TIMEOUT);
  ends["failed"] = int(FAILED);
  ends["work_limit"] = int(WORK_LIMIT);
  ends["not_finite"] = int(NOT_FINITE_HIT);
  ends["not_finite_apex"] = int(NOT_FINITE_APEX);
  ends["foot_below_apex"] = int(FOOT_BELOW_APEX);
  m.attr("LAW_CODES") = laws;
  m.attr("EVENT_CODES") = events;
  m.attr("END_CODES") = ends;
  guards["touchdown"] = int(TOUCHDOWN);
  guards["liftoff"] = int(LIFTOFF);
  guards["trunk_on_ground"] = int(TRUNK);
  guards["hip_on_ground"] = int(HIP);
  guards["leg_collapsed"] = int(COLLAPSE);
  guards["apex"] = int(APEX);
  guards["bottom"] = int(BOTTOM);
  modes["flight"] = int(FLIGHT);
  modes["stance"] = int(STANCE);
  resets["none"] = int(NO_RESET);
  resets["impact"] = int(IMPACT);
  resets["held"] = int(HELD);
  next["section"] = int(TO_SECTION);
  next["fall"] = int(TO_FALL);
  m.attr("GUARD_CODES") = guards;
  m.attr("MODE_CODES") = modes;
  m.attr("RESET_CODES") = resets;
  m.attr("NEXT_CODES") = next;

  nb::class_<Result>(m, "Result")
      .def_ro("apexes", &Result::apexes)
      .def_ro("event_kind", &Result::event_kind)
      .def_ro("event_t", &Result::event_t)
      .def_ro("event_before", &Result::event_before)
      .def_ro("event_after", &Result::event_after)
      .def_ro("event_energy", &Result::event_energy)
      .def_ro("impulse", &Result::impulse)
      .def_ro("step_start", &Result::step_start)
      .def_ro("min_leg", &Result::min_leg)
      .def_ro("part_min_leg", &Result::part_min_leg)
      .def_ro("end_y", &Result::end_y)
      .def_ro("end_t", &Result::end_t)
      .def_ro("fall_kind", &Result::fall_kind)
      .def_ro("fall_phase", &Result::fall_phase)
      .def_ro("fall_exit", &Result::fall_exit)
      .def_ro("fall_t", &Result::fall_t)
      .def_ro("fall_y", &Result::fall_y)
      .def_ro("nfev", &Result::nfev)
      .def_ro("seg_phase", &Result::seg_phase)
      .def_ro("seg_ts", &Result::seg_ts)
      .def_ro("seg_t_old", &Result::seg_t_old)
      .def_ro("seg_t", &Result::seg_t)
      .def_ro("seg_y_old", &Result::seg_y_old)
      .def_ro("seg_F", &Result::seg_F);

  nb::class_<VarResult>(m, "VarResult")
      .def_ro("matrix", &VarResult::matrix)
      .def_ro("parameter_jacobian", &VarResult::parameter_jacobian)
      .def_ro("apex", &VarResult::apex)
      .def_ro("fall_kind", &VarResult::fall_kind)
      .def_ro("fall_phase", &VarResult::fall_phase)
      .def_ro("fall_exit", &VarResult::fall_exit)
      .def_ro("fall_t", &VarResult::fall_t)
      .def_ro("fall_y", &VarResult::fall_y)
      .def_ro("nfev", &VarResult::nfev);

  nb::class_<Core>(m, "Core")
      .def(nb::init<const std::string&, const std::string&, int, int, int, double, const std::vector<int>&,
                    const std::vector<int>&, const std::vector<double>&, const std::vector<double>&,
                    const std::vector<int>&, const std::vector<double>&, const std::vector<int>&>(),
           nb::arg("model"), nb::arg("flight_model"), nb::arg("contact_frame"), nb::arg("foot_frame"),
           nb::arg("hip_joint"), nb::arg("radius"), nb::arg("spring_index"), nb::arg("spring_law"),
           nb::arg("spring_stiffness"), nb::arg("spring_rest"), nb::arg("held"), nb::arg("rest"),
           nb::arg("section"))
      .def_ro("n", &Core::n)
      .def("load_generated", &Core::load_generated, nb::arg("path"))
      .def("unload_generated",
           [](Core& c) {
             c.generated.reset();
             c.id = Core::next_id();
           })
      .def_prop_ro("has_generated", [](const Core& c) { return c.generated != nullptr; })
      .def("check_generated", &Core::check_generated, nb::arg("Y"))
      .def(
          "flight_flow",
          [](const Core& c, const VectorXd& y) {
            Work w(c);
            VectorXd dy;
            c.flight_flow(w, y, dy);
            return dy;
          },
          nb::arg("y"))
      .def(
          "stance",
          [](const Core& c, const VectorXd& y) {
            Work w(c);
            VectorXd qdd;
            Eigen::Vector2d lambda;
            c.stance(w, y, qdd, lambda);
            return std::make_tuple(qdd, VectorXd(lambda));
          },
          nb::arg("y"))
      .def(
          "impact",
          [](const Core& c, const VectorXd& y) {
            Work w(c);
            VectorXd yp;
            Eigen::Vector2d impulse;
            c.impact(w, y, yp, impulse);
            return std::make_tuple(yp, VectorXd(impulse));
          },
          nb::arg("y"))
      .def(
          "energy",
          [](const Core& c, const VectorXd& y) {
            Work w(c);
            return c.energy(w, y);
          },
          nb::arg("y"))
      .def(
          "guard",
          [](const Core& c, int g, const VectorXd& y, double min_leg) {
            Work w(c);
            return c.guard(w, g, y, min_leg);
          },
          nb::arg("guard"), nb::arg("y"), nb::arg("min_leg"))
      .def(
          "simulate",
          [](const Core& c, const VectorXd& x, int steps, double rtol, double atol, double max_time, long max_calls,
             double min_leg, double x0, bool record, int start_phase, int stop_event, const VectorXd& y_start,
             double t_start) {
            if (c.phases.empty()) throw std::invalid_argument("compiled core: no phase table (set_phases)");
            if (x.size() != (long)c.section.size()) throw std::invalid_argument("compiled core: bad section size");
            if (start_phase < -1 || start_phase >= (int)c.phases.size() || stop_event < -1 ||
                stop_event > EV_BOTTOM || (y_start.size() != 0 && y_start.size() != 2 * c.n) ||
                (start_phase >= 0 && y_start.size() == 0))
              throw std::invalid_argument("compiled core: bad start phase, stop event or start state");
            nb::gil_scoped_release release;
            return simulate(c, x, steps, rtol, atol, max_time, max_calls, min_leg, x0, record, start_phase, stop_event,
                            y_start, t_start);
          },
          nb::arg("x"), nb::arg("steps"), nb::arg("rtol"), nb::arg("atol"), nb::arg("max_time"),
          nb::arg("max_calls"), nb::arg("min_leg"), nb::arg("x0"), nb::arg("record") = false,
          nb::arg("start_phase") = -1, nb::arg("stop_event") = -1, nb::arg("y_start") = VectorXd(),
          nb::arg("t_start") = 0.0)
      .def("set_phases", &Core::set_phases, nb::arg("modes"), nb::arg("guards"), nb::arg("events"),
           nb::arg("resets"), nb::arg("next"))
      .def(
          "reset_held",
          [](const Core& c, const VectorXd& y) {
            if (y.size() != 2 * c.n) throw std::invalid_argument("compiled core: bad state size");
            VectorXd out = y;
            c.reset_held(out);
            return out;
          },
          nb::arg("y"))
      .def("with_rest", &Core::with_rest, nb::arg("spring_rest"), nb::arg("held_rest"))
      .def_prop_ro("spring_rest", [](const Core& c) {
        std::vector<double> out;
        for (const auto& s : c.springs) out.push_back(s.rest);
        return out;
      })
      .def_ro("held_rest", &Core::rest)
      .def(
          "sample_terms",
          [](const Core& c, const MatrixXd& Y, const Eigen::VectorXi& phase) {
            if (Y.cols() != 2 * c.n || Y.rows() != phase.size())
              throw std::invalid_argument("compiled core: bad samples");
            Work w(c);
            MatrixXd grf = MatrixXd::Zero(Y.rows(), 2);
            VectorXd e(Y.rows());
            for (long i = 0; i < Y.rows(); ++i) {
              const VectorXd y = Y.row(i).transpose();
              if (phase[i] == STANCE) {
                VectorXd qdd;
                Eigen::Vector2d lambda;
                c.stance(w, y, qdd, lambda);
                grf.row(i) = lambda.transpose();
              }
              e[i] = c.energy(w, y);
            }
            return std::make_tuple(grf, e);
          },
          nb::arg("Y"), nb::arg("phase"))
      .def(
          "variational",
          [](const Core& c, const VectorXd& x, int steps, double rtol, double atol, double max_time, long max_calls,
             double min_leg, const std::vector<std::vector<const Core*>>& cores,
             const std::vector<std::vector<double>>& weights, const std::vector<double>& h) {
            if (x.size() != (long)c.section.size()) throw std::invalid_argument("compiled core: bad section size");
            if (c.phases.empty()) throw std::invalid_argument("compiled core: no phase table (set_phases)");
            if (cores.size() != weights.size() || cores.size() != h.size())
              throw std::invalid_argument("compiled core: bad parameter models");
            std::vector<Perturbation> around;
            for (size_t k = 0; k < cores.size(); ++k) {
              if (cores[k].size() != weights[k].size()) throw std::invalid_argument("compiled core: bad weights");
              for (const Core* p : cores[k])
                if (p->n != c.n || p->section != c.section)
                  throw std::invalid_argument("compiled core: a parameter model of another layout");
              around.push_back({cores[k], weights[k], h[k]});
            }
            nb::gil_scoped_release release;
            return variational(c, x, steps, rtol, atol, max_time, max_calls, min_leg, around);
          },
          nb::arg("x"), nb::arg("steps"), nb::arg("rtol"), nb::arg("atol"), nb::arg("max_time"),
          nb::arg("max_calls"), nb::arg("min_leg"), nb::arg("cores"), nb::arg("weights"), nb::arg("h"))
      .def(
          "flow_jacobian",
          [](const Core& c, int mode, const VectorXd& y, bool generated) {
            Work w(c, generated);
            VectorXd f;
            return flow_jacobian(c, w, mode == 1 ? STANCE : FLIGHT, y, f);
          },
          nb::arg("mode"), nb::arg("y"), nb::arg("generated") = false)
      .def(
          "impact_jacobian",
          [](const Core& c, const VectorXd& y) {
            Work w(c, false);
            return impact_jacobian(c, w, y);
          },
          nb::arg("y"))
      .def(
          "guard_gradient",
          [](const Core& c, int guard, const VectorXd& y) {
            Work w(c, false);
            return guard_gradient(c, w, guard, y);
          },
          nb::arg("guard"), nb::arg("y"))
      .def(
          "apex_batch",
          [](const Core& c, const MatrixXd& X, int steps, double rtol, double atol, double max_time, long max_calls,
             double min_leg, int threads) {
            if (c.phases.empty()) throw std::invalid_argument("compiled core: no phase table (set_phases)");
            if (X.cols() != (long)c.section.size()) throw std::invalid_argument("compiled core: bad section size");
            nb::gil_scoped_release release;
            return apex_batch(c, X, steps, rtol, atol, max_time, max_calls, min_leg, threads);
          },
          nb::arg("X"), nb::arg("steps"), nb::arg("rtol"), nb::arg("atol"), nb::arg("max_time"),
          nb::arg("max_calls"), nb::arg("min_leg"), nb::arg("threads") = 1);
}
