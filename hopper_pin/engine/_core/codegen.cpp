// The generator of hopper-pin's generated tier (hopper_pin/codegen.py compiles it once per
// machine): Pinocchio's own algorithms run on casadi::SX for one model, and CasADi writes them
// out as C code.
//
//   codegen MODEL FLIGHT_MODEL|- CONTACT_FRAME OUT_DIR
//
// MODEL and FLIGHT_MODEL are files holding Model::saveToString() of the model the Python loader
// built and checked and of its flight model (held joints locked; "-" for none). OUT_DIR gets
// hopper_terms.c with hopper_stance_terms(q, v) -> (M, h, J, a): the mass matrix, the bias forces
// (nonLinearEffects), the x and z rows of the contact frame's LOCAL_WORLD_ALIGNED Jacobian and of
// its classical acceleration at zero joint acceleration; and, with a flight model,
// hopper_flight_acc(q, v, tau) -> ABA's accelerations; and hopper_stance_jac, hopper_flight_jac,
// their exact Jacobians (CasADi's algorithmic differentiation of the same expressions) for the
// variational equations. Every output is dense and column-major.
//
// Most of the compile time is Pinocchio's templates on SX, so codegen.py compiles the file in
// three parts at once and links them: HOPPER_CODEGEN_PART 1 is the stance terms, 2 the flight
// ABA, 3 main (the models' loading); 0, the default, is the whole program in one.
#ifndef HOPPER_CODEGEN_PART
#define HOPPER_CODEGEN_PART 0
#endif
#define HOPPER_PART(k) (HOPPER_CODEGEN_PART == 0 || HOPPER_CODEGEN_PART == (k))

#include <pinocchio/autodiff/casadi.hpp>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#if HOPPER_PART(3)
#include <pinocchio/serialization/model.hpp>
#endif

#include <casadi/casadi.hpp>

#include <exception>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>

using SX = casadi::SX;
using ADModel = pinocchio::ModelTpl<SX>;
using ADData = pinocchio::DataTpl<SX>;
using ADVector = Eigen::Matrix<SX, Eigen::Dynamic, 1>;

casadi::Function stance_terms(const pinocchio::Model& model, pinocchio::FrameIndex contact);
casadi::Function stance_jacobians(const casadi::Function& terms);
casadi::Function flight_acc(const pinocchio::Model& model);
casadi::Function flight_jacobians(const casadi::Function& acc);

#if HOPPER_PART(1) || HOPPER_PART(2)
// An entry of an Eigen matrix of SX: storage an algorithm never wrote is an empty SX, a zero.
static SX entry(const SX& s) { return s.is_empty() ? SX(0) : s; }

static ADVector symbols(const SX& s, int n) {
  ADVector v(n);
  for (int i = 0; i < n; ++i) v[i] = s(i);
  return v;
}
#endif

#if HOPPER_PART(1)
casadi::Function stance_terms(const pinocchio::Model& model, pinocchio::FrameIndex contact) {
  const int n = model.nv;
  ADModel ad = model.cast<SX>();
  ADData d(ad);
  const SX cq = SX::sym("q", n), cv = SX::sym("v", n);
  const ADVector q = symbols(cq, n), v = symbols(cv, n), zero = ADVector::Constant(n, SX(0));
  pinocchio::crba(ad, d, q);  // the upper triangle
  SX M = SX::zeros(n, n), h = SX::zeros(n, 1), J = SX::zeros(2, n), a = SX::zeros(2, 1);
  for (int i = 0; i < n; ++i)
    for (int j = i; j < n; ++j) {
      const SX mij = entry(d.M(i, j));
      M(i, j) = mij;
      M(j, i) = mij;
    }
  const ADVector bias = pinocchio::nonLinearEffects(ad, d, q, v);
  for (int i = 0; i < n; ++i) h(i) = entry(bias[i]);
  pinocchio::forwardKinematics(ad, d, q, v, zero);
  pinocchio::computeJointJacobians(ad, d);
  pinocchio::updateFramePlacements(ad, d);
  Eigen::Matrix<SX, 6, Eigen::Dynamic> J6 = Eigen::Matrix<SX, 6, Eigen::Dynamic>::Constant(6, n, SX(0));
  pinocchio::getFrameJacobian(ad, d, contact, pinocchio::LOCAL_WORLD_ALIGNED, J6);
  const Eigen::Matrix<SX, 3, 1> acc =
      pinocchio::getFrameClassicalAcceleration(ad, d, contact, pinocchio::LOCAL_WORLD_ALIGNED).linear();
  for (int j = 0; j < n; ++j) {
    J(0, j) = entry(J6(0, j));
    J(1, j) = entry(J6(2, j));
  }
  a(0) = entry(acc[0]);
  a(1) = entry(acc[2]);
  return casadi::Function("hopper_stance_terms", {cq, cv}, {densify(M), densify(h), densify(J), densify(a)});
}

// The exact Jacobians of the stance terms for the variational equations: d vec(M)/dq (n^2 x n),
// dh/dq, dh/dv (n x n), d vec(J)/dq (2n x n), da/dq, da/dv (2 x n); vec is column-major.
casadi::Function stance_jacobians(const casadi::Function& terms) {
  const SX q = SX::sym("q", terms.size1_in(0)), v = SX::sym("v", terms.size1_in(1));
  const std::vector<SX> out = terms(std::vector<SX>{q, v});
  auto vec = [](const SX& m) { return SX::reshape(m, m.numel(), 1); };
  return casadi::Function(
      "hopper_stance_jac", {q, v},
      {densify(jacobian(vec(out[0]), q)), densify(jacobian(out[1], q)), densify(jacobian(out[1], v)),
       densify(jacobian(vec(out[2]), q)), densify(jacobian(out[3], q)), densify(jacobian(out[3], v))});
}
#endif

#if HOPPER_PART(2)
casadi::Function flight_acc(const pinocchio::Model& model) {
  const int n = model.nv;
  ADModel ad = model.cast<SX>();
  ADData d(ad);
  const SX cq = SX::sym("q", n), cv = SX::sym("v", n), ct = SX::sym("tau", n);
  const ADVector acc = pinocchio::aba(ad, d, symbols(cq, n), symbols(cv, n), symbols(ct, n));
  SX a = SX::zeros(n, 1);
  for (int i = 0; i < n; ++i) a(i) = entry(acc[i]);
  return casadi::Function("hopper_flight_acc", {cq, cv, ct}, {densify(a)});
}

// The flight ABA's exact Jacobians da/dq, da/dv, da/dtau (each n x n).
casadi::Function flight_jacobians(const casadi::Function& acc) {
  const int n = (int)acc.size1_in(0);
  const SX q = SX::sym("q", n), v = SX::sym("v", n), t = SX::sym("tau", n);
  const SX a = acc(std::vector<SX>{q, v, t})[0];
  return casadi::Function("hopper_flight_jac", {q, v, t},
                          {densify(jacobian(a, q)), densify(jacobian(a, v)), densify(jacobian(a, t))});
}
#endif

#if HOPPER_PART(3)
static std::string slurp(const char* path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(std::string("cannot read ") + path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

int main(int argc, char** argv) {
  if (argc != 5) {
    std::cerr << "usage: codegen MODEL FLIGHT_MODEL|- CONTACT_FRAME OUT_DIR\n";
    return 2;
  }
  try {
    pinocchio::Model model;
    model.loadFromString(slurp(argv[1]));
    const unsigned long contact = std::stoul(argv[3]);
    if (contact >= model.frames.size()) throw std::runtime_error("contact frame out of range");
    casadi::Dict options = {{"with_header", false}, {"casadi_real", "double"}, {"casadi_int", "long long int"}};
    casadi::CodeGenerator gen("hopper_terms.c", options);
    const casadi::Function terms = stance_terms(model, static_cast<pinocchio::FrameIndex>(contact));
    gen.add(terms);
    gen.add(stance_jacobians(terms));
    if (std::string(argv[2]) != "-") {
      pinocchio::Model flight;
      flight.loadFromString(slurp(argv[2]));
      const casadi::Function acc = flight_acc(flight);
      gen.add(acc);
      gen.add(flight_jacobians(acc));
    }
    gen.generate(std::string(argv[4]) + "/");
  } catch (const std::exception& e) {
    std::cerr << "codegen: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
#endif
