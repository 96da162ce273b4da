// Small dense LU for the core's KKT systems.
#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Dense>

namespace hopper {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// LU factorization with partial pivoting (row interchanges, as LAPACK's getf2) of the small
// KKT matrices, on storage kept from call to call: Eigen's PartialPivLU spends more time on its
// block logic than on the arithmetic at these sizes. A zero pivot gives non-finite solutions
// (each caller says what they mean: a non-finite state for the hoppers' core, dependent
// contacts for a body's).
struct SmallLU {
  MatrixXd lu;
  std::vector<int> pivot;
  VectorXd inverse;  // 1 / U's diagonal
  int n = 0;

  void compute(const MatrixXd& a) {
    lu = a;
    n = (int)a.rows();
    pivot.resize(n);
    inverse.resize(n);
    for (int k = 0; k < n; ++k) {
      int p = k;
      double best = std::abs(lu(k, k));
      for (int i = k + 1; i < n; ++i)
        if (std::abs(lu(i, k)) > best) {
          best = std::abs(lu(i, k));
          p = i;
        }
      pivot[k] = p;
      if (p != k) lu.row(k).swap(lu.row(p));
      const double d = 1.0 / lu(k, k);
      inverse[k] = d;
      for (int i = k + 1; i < n; ++i) lu(i, k) *= d;
      for (int j = k + 1; j < n; ++j) {
        const double u = lu(k, j);
        for (int i = k + 1; i < n; ++i) lu(i, j) -= lu(i, k) * u;
      }
    }
  }

  // b <- A^-1 b for each column of b (n rows).
  template <class B>
  void solve_in_place(B& b) const {
    for (int k = 0; k < n; ++k)
      if (pivot[k] != k) b.row(k).swap(b.row(pivot[k]));
    for (long c = 0; c < b.cols(); ++c) {
      for (int k = 0; k < n; ++k) {
        const double v = b(k, c);
        for (int i = k + 1; i < n; ++i) b(i, c) -= lu(i, k) * v;
      }
      for (int k = n - 1; k >= 0; --k) {
        b(k, c) *= inverse[k];
        const double v = b(k, c);
        for (int i = 0; i < k; ++i) b(i, c) -= lu(i, k) * v;
      }
    }
  }
};

}  // namespace hopper
