// The spring laws of hopper_pin/model/springs.py, for the core.
#pragma once

#include <cmath>

namespace hopper {

// Spring laws of springs.py: u = dU/d(delta), delta = rest - q.
enum Law { LINEAR = 0, CUBIC = 1, EXPONENTIAL = 2 };

struct Spring {
  int index;
  int law;
  double k;
  double rest;

  double force(double q) const {
    const double d = rest - q;
    switch (law) {
      case LINEAR: return k * d;
      case CUBIC: return k * (d * d * d);
      default: return 2.0 * k * std::sinh(d);
    }
  }
  // du/dq (springs.py's dforce: minus the law's tangent stiffness)
  double dforce(double q) const {
    const double d = rest - q;
    switch (law) {
      case LINEAR: return -k;
      case CUBIC: return -3.0 * k * d * d;
      default: return -2.0 * k * std::cosh(d);
    }
  }
  double energy(double q) const {
    const double d = rest - q;
    switch (law) {
      case LINEAR: return 0.5 * k * d * d;
      case CUBIC: return 0.25 * k * ((d * d) * (d * d));
      default: return 2.0 * k * (std::cosh(d) - 1.0);
    }
  }
};

}  // namespace hopper
