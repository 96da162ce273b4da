"""The paper's numbers (Ossadnik et al., ICRA 2021), for side-by-side reports only.

Nothing here is used to build or tune a model except ``TABLE_I``, the model parameters.
``TABLE_II`` and ``TABLE_III`` were evidently computed with a 5 cm spherical foot (docs/conventions.md).
"""

from __future__ import annotations

from types import MappingProxyType

# Table I: xacro arguments of robots/hopper.urdf.xacro per model. UTLS has no stiffness in the
# paper; 10 Nm/rad as CHLS (issue #3).
_COMMON = {
    "mass": "12.0",
    "l0": "0.5",
    "trunk_inertia": "0.5",
    "leg_inertia": "0.11",
    "leg_stiffness": "3000.0",
}
TABLE_I = MappingProxyType(
    {
        "chls": {**_COMMON, "d": "0.0", "hip_law": "linear", "hip_stiffness": "10.0"},
        "chcs": {**_COMMON, "d": "0.0", "hip_law": "cubic", "hip_stiffness": "19.98"},
        "utls": {**_COMMON, "d": "0.2", "hip_law": "linear", "hip_stiffness": "10.0"},
        "utcs": {**_COMMON, "d": "0.2", "hip_law": "cubic", "hip_stiffness": "10.0"},
        "utes": {**_COMMON, "d": "0.2", "hip_law": "exponential", "hip_stiffness": "2.0"},
    }
)

# Table II: fixed points [x, z, theta, phi, l, xdot, zdot, thetadot, phidot, ldot].
# UTES prints theta = 3.34 and phi = 3.32 without an exponent; its other columns suggest 3.34e-06.
TABLE_II = MappingProxyType(
    {
        "chls": (0.00, 0.637, 9.91e-08, -1.12e-07, 0.500, 5.00, 0.000, -1.78, 10.5, 0.00),
        "chcs": (0.00, 0.579, 1.75e-06, -8.05e-07, 0.500, 5.00, 0.00, -1.59, 9.45, 0.00),
        "utcs": (0.00, 1.00, 6.46e-06, 5.89e-06, 0.500, 5.00, 0.00, -0.587, 6.83, 0.00),
        "utes": (0.00, 1.24, 3.34, 3.32, 0.500, 5.00, 0.00, -0.538, 6.39, 0.00),
    }
)

# Table III: eigenvalues of the monodromy matrix, in the paper's order.
TABLE_III = MappingProxyType(
    {
        "chls": (-5.78, 2.24, 1.00, -0.187, -0.0511, -1.23e-05),
        "chcs": (-3.48, 1.62, 1.00, 0.0485, 3.02e-06, -0.773),
        "utcs": (33.5, -9.42, 1.00, 0.117, 0.0183, -0.000316),
        "utes": (-56.1, 22.8, 0.999, -0.0298, -0.0117, 0.000564),
    }
)

# Text: energy change over the cycle (J) and steps before failure.
ENERGY_CHANGE = MappingProxyType({"chls": -0.012, "chcs": -0.002, "utcs": -0.016, "utes": -0.016})
STEPS_BEFORE_FAILURE = MappingProxyType({"chls": 5, "chcs": 5, "utcs": 3, "utes": 3})
CHLS_LEADING_EIGENVALUES_TEXT = (-5.775, 2.243)
