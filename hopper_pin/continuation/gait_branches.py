"""The gait problems of continuation: the apex map of a hopper as a branch problem.

:class:`GaitBranch` is the apex map of a hopper in any registry parameter or the forward speed,
:class:`DoubledGaitBranch` its period-2 problem (two steps, the energy restored between them);
:func:`switch_gait_branch` leaves a hopper branch at a BP or PD point, and :func:`branch_rows` is
a hopper branch's table. The continuation itself is :mod:`hopper_pin.continuation.engine`'s.
Speeds in m/s; ``tol`` bounds a corrected point's residual ``max|F|``.
"""

from __future__ import annotations

import numpy as np

from hopper_pin.continuation.engine import Branch, evaluate_point
from hopper_pin.continuation.switching import crossing_tangent, switch_branch
from hopper_pin.errors import InputError
from hopper_pin.gaits.analysis import apex_energy, cycle_measures, eigen_analysis, energy_gradient
from hopper_pin.hybrid.simulation import collapsed_leg_length, simulate
from hopper_pin.maps.poincare import ApexMap
from hopper_pin.model.hopper import Hopper
from hopper_pin.model.varied import SPEED, SPEED_COORDINATE, Varied, numeric_parameters
from hopper_pin.settings import DEFAULT_MAX_SPEED_MISMATCH


class GaitBranch:
    """The apex map of a hopper as a branch problem in ``parameter`` (a numeric registry name, or
    ``speed`` for the forward speed ``xdot``: :class:`~hopper_pin.model.varied.Varied`): ``z``
    the free apex coordinates (all but ``xdot``), ``F = P(x)[z] - z``, the Jacobian and
    multipliers from the variational equations."""

    def __init__(self, hopper: Hopper, parameter: str, speed: float = 5.0, **map_options) -> None:
        self.varied = Varied(parameter)
        if not self.varied.known(hopper):
            raise InputError(
                f"--param {parameter}: expected a numeric parameter, one of "
                f"{', '.join(numeric_parameters(hopper))}, or {SPEED}"
            )
        self.hopper, self.parameter, self.speed = hopper, parameter, float(speed)
        self.map = ApexMap(hopper, method="variational", **map_options)
        layout = hopper.layout
        self.k = layout.index(SPEED_COORDINATE)
        self.free = [i for i in range(layout.section_size) if i != self.k]
        self.size = len(self.free)
        self.steps = self.map.steps
        """Apex-to-apex steps per point of the branch (1; 2 on a :class:`DoubledGaitBranch`)."""
        self._last: tuple[bytes, object] | None = None
        self._eig: tuple[bytes, object] | None = None
        self._cycles: dict[bytes, object] = {}

    def apex(self, u: np.ndarray) -> np.ndarray:
        x = np.empty(self.size + 1)
        x[self.free] = u[:-1]
        x[self.k] = self.varied.section_speed(u[-1], self.speed)
        return x

    def start(self, apex: np.ndarray) -> np.ndarray:
        """``u`` of an apex section state at the current parameter value."""
        lam = self.varied.value(self.hopper, apex, self.speed)
        return np.append(np.asarray(apex, dtype=float)[self.free], lam)

    def _values(self, u: np.ndarray) -> dict:
        return self.varied.parameters(u[-1])

    def _jac(self, u: np.ndarray):
        key = u.tobytes()
        if self._last is None or self._last[0] != key:
            try:
                mono = self.map.jacobian(self.apex(u), self._values(u), (self.parameter,))
            except ValueError:  # a parameter value the model refuses
                mono = None
            self._last = (key, mono if mono is not None and mono.success else None)
        return self._last[1]

    def residual(self, u: np.ndarray) -> np.ndarray | None:
        try:
            value = self.map(self.apex(u), self._values(u)).apex
        except ValueError:
            return None
        return None if value is None else value[self.free] - u[:-1]

    def jacobian(self, u: np.ndarray) -> np.ndarray | None:
        mono = self._jac(u)
        if mono is None:
            return None
        Fz = mono.matrix[np.ix_(self.free, self.free)] - np.eye(self.size)
        return np.hstack((Fz, mono.parameter_jacobian[self.free]))

    def cycle(self, u: np.ndarray):
        """The :class:`~hopper_pin.gaits.analysis.CycleMeasures` of one recorded cycle at ``u`` (the
        map's ``steps`` steps; None if it falls), computed once per point (the monitors and the
        table share it)."""
        key = u.tobytes()
        if key not in self._cycles:
            if len(self._cycles) > 10_000:
                self._cycles.clear()
            dyn = self.map.dynamics(self._values(u))
            k = self.steps
            sim = simulate(dyn, self.apex(u), k, rtol=self.map.rtol, atol=self.map.atol, record=True)
            self._cycles[key] = cycle_measures(dyn, sim, k) if len(sim.steps) == k else None
        return self._cycles[key]

    def monitors(self, u: np.ndarray) -> dict:
        """MONITORS at ``u`` (m, N, m/s): the foot's height above the ground at the apex, and from
        one recorded cycle the minimum vertical ground force, the leg's margin to collapse, its
        stretch at liftoff and the base's vertical velocity at touchdown and liftoff."""
        dyn = self.map.dynamics(self._values(u))
        q = dyn.layout.full(self.apex(u))[: dyn.layout.nq]
        out = {"GR": float(dyn.foot_position(q)[1] - dyn.hopper.foot.radius)}
        m = self.cycle(u)
        if m is not None:
            out.update(
                NG=float(m.min_grf_z),
                LC=float(m.min_leg_length - collapsed_leg_length(dyn.hopper)),
                EN=float(m.liftoff_stretch),
                ET=float(m.touchdown_zdot),
                EL=float(m.liftoff_zdot),
            )
        return out

    def _eigen(self, u: np.ndarray):
        key = u.tobytes()
        if self._eig is None or self._eig[0] != key:
            mono = self._jac(u)
            eig = None
            if mono is not None:
                grad = energy_gradient(self.map.dynamics(self._values(u)), self.apex(u))
                eig = eigen_analysis(mono.matrix, mono.matrix, grad)
            self._eig = (key, eig)
        return self._eig[1]

    def level_jacobian(self, u: np.ndarray) -> np.ndarray | None:
        """The Jacobian of one step on the energy level at ``u``: the map ``z -> P(z, xi)[z]``
        with ``xdot = xi(z)`` set so that the energy stays at its value at ``u``,
        ``DP[z, z] - DP[z, xdot] dE/dz / (dE/dxdot)``. For a map that conserves energy its
        eigenvalues are the multipliers without the energy one; for a lossy one they differ from
        them by about the loss (CHLS: 1e-4)."""
        mono = self._jac(u)
        if mono is None:
            return None
        return self._on_level(mono.matrix, energy_gradient(self.map.dynamics(self._values(u)), self.apex(u)))

    def _on_level(self, DP: np.ndarray, grad: np.ndarray) -> np.ndarray:
        """``DP`` of one step on the energy level whose gradient at the step's start is ``grad``."""
        f, k = self.free, self.k
        return DP[np.ix_(f, f)] - np.outer(DP[f, k], grad[f] / grad[k])

    def multipliers(self, u: np.ndarray) -> np.ndarray | None:
        """The multipliers of ``DP`` without the energy one (the eigenvalue whose left
        eigenvector is the energy gradient's direction, ~1; ``analysis.eigen_analysis``)."""
        eig = self._eigen(u)
        return None if eig is None else np.delete(eig.values, eig.energy_index)

    def energy_multiplier(self, u: np.ndarray) -> complex | None:
        """The energy multiplier: exactly 1 for a map that conserves energy to first order (a
        passive cycle), so its distance from 1 bounds the multipliers' error there (for a lossy
        cycle it also holds the loss, and the bound is conservative)."""
        eig = self._eigen(u)
        return None if eig is None else complex(eig.values[eig.energy_index])


class DoubledGaitBranch(GaitBranch):
    """The period-2 problem of a :class:`GaitBranch`: two steps of the apex map, with the
    energy restored at the middle apex (``xdot`` set so that the energy is the first apex's).

    The period-1 branch holds ``xdot`` and drops its equation, so a lossy cycle's speed comes
    back off by its mismatch, which a second plain step amplifies: the plain two-step map does
    not have the period-1 points as fixed points, and nothing branches off at a period
    doubling. With the energy restored it does: every period-1 point is a fixed point, the
    multipliers are those of two steps on the energy level (:meth:`level_jacobian`; the gait's
    without the energy one, to the loss), and at a PD the period-2 branch crosses. Its points
    come back after two steps up to the energy restored at the middle apex; the table's
    measures (speed mismatch, losses) come from the two steps simulated without it."""

    def __init__(self, hopper: Hopper, parameter: str, speed: float = 5.0, **map_options) -> None:
        super().__init__(hopper, parameter, speed, **{**map_options, "steps": 1})
        self.steps = 2
        self._pair: tuple[bytes, object] | None = None
        self._pair_jac: tuple[bytes, object] | None = None

    def _restore(self, dyn, x: np.ndarray, target: float) -> np.ndarray | None:
        """``x`` with ``xdot`` moved to the nearer root of ``E(x) = target`` (the energy is
        quadratic in ``xdot``); None if no ``xdot`` reaches ``target``."""

        def e(dx: float) -> float:
            y = x.copy()
            y[self.k] += dx
            return apex_energy(dyn, y)

        e0, ep, em = e(0.0), e(1.0), e(-1.0)
        a, b, c = (ep + em - 2.0 * e0) / 2.0, (ep - em) / 2.0, e0 - target
        disc = b * b - 4.0 * a * c
        if not (disc >= 0.0 and a > 0.0):
            return None
        root = np.sqrt(disc)
        y = x.copy()
        y[self.k] += -2.0 * c / (b + root if b >= 0.0 else b - root)
        return y

    def _two(self, u: np.ndarray):
        """``(x0, x1, x1 restored, x2)`` at ``u``, or None where a step fails."""
        key = u.tobytes()
        if self._pair is None or self._pair[0] != key:
            x0, pair = self.apex(u), None
            try:
                dyn = self.map.dynamics(self._values(u))
                x1 = self.map(x0, self._values(u)).apex
                x1r = None if x1 is None else self._restore(dyn, x1, apex_energy(dyn, x0))
                x2 = None if x1r is None else self.map(x1r, self._values(u)).apex
                pair = None if x2 is None else (x0, x1, x1r, x2)
            except ValueError:  # a parameter value the model refuses
                pass
            self._pair = (key, pair)
        return self._pair[1]

    def residual(self, u: np.ndarray) -> np.ndarray | None:
        two = self._two(u)
        return None if two is None else two[3][self.free] - two[0][self.free]

    def _energy_slope(self, u: np.ndarray, x: np.ndarray) -> float:
        """``dE/dp`` (J per unit) at the apex state ``x`` for the registry parameter, by central
        differences (0 for the speed)."""
        if self.varied.on_section:
            return 0.0
        p = float(u[-1])
        h = 1e-6 * max(1.0, abs(p))
        up, down = (apex_energy(self.map.dynamics({self.parameter: p + s}), x) for s in (h, -h))
        return (up - down) / (2.0 * h)

    def _pieces(self, u: np.ndarray):
        """Per step: ``DP``, ``dP/dp`` (zeros for the speed) and the energy gradient at its
        start, and ``dE/dp`` there; None where a step fails."""
        key = u.tobytes()
        if self._pair_jac is None or self._pair_jac[0] != key:
            two, pieces = self._two(u), None
            wrt = self.varied.wrt
            if two is not None:
                dyn = self.map.dynamics(self._values(u))
                pieces = []
                for x in (two[0], two[2]):
                    mono = self.map.jacobian(x, self._values(u), wrt)
                    if mono is None or not mono.success:
                        pieces = None
                        break
                    dp = mono.parameter_jacobian[:, 0] if wrt else np.zeros(len(x))
                    pieces.append((mono.matrix, dp, energy_gradient(dyn, x), self._energy_slope(u, x)))
            self._pair_jac = (key, pieces)
        return self._pair_jac[1]

    def jacobian(self, u: np.ndarray) -> np.ndarray | None:
        """``[F_z | F_lam]`` by the chain rule through both steps and the restoration of the
        energy (whose ``xdot`` follows from the implicit function theorem)."""
        pieces = self._pieces(u)
        if pieces is None:
            return None
        (DP0, dp0, g0, e0), (DP1, dp1, g1, e1) = pieces
        n, m, f, k = len(g0), self.size, self.free, self.k
        X0 = np.zeros((n, m + 1))
        X0[f, np.arange(m)] = 1.0
        if self.varied.on_section:
            X0[k, m] = 1.0
        lam = np.zeros(m + 1)
        lam[m] = 1.0
        E0 = g0 @ X0 + e0 * lam
        X1 = DP0 @ X0 + np.outer(dp0, lam)
        X1[k] = (E0 - g1[f] @ X1[f] - e1 * lam) / g1[k]
        X2 = DP1 @ X1 + np.outer(dp1, lam)
        return X2[f] - X0[f]

    def level_jacobian(self, u: np.ndarray) -> np.ndarray | None:
        """The two steps on the energy level: the product of each step's."""
        pieces = self._pieces(u)
        if pieces is None:
            return None
        (DP0, _, g0, _), (DP1, _, g1, _) = pieces
        return self._on_level(DP1, g1) @ self._on_level(DP0, g0)

    def multipliers(self, u: np.ndarray) -> np.ndarray | None:
        """The eigenvalues of :meth:`level_jacobian`: the period-2 orbit's multipliers."""
        L = self.level_jacobian(u)
        return None if L is None else np.linalg.eigvals(L)

    def energy_multiplier(self, u: np.ndarray) -> complex | None:
        """None: the energy is restored, so no multiplier measures the others' accuracy."""
        return None


def switch_gait_branch(
    hopper: Hopper, parameter: str, speed: float, u: np.ndarray, label: str, *, tol: float = 1e-10,
    map_options: dict | None = None, **options,
) -> tuple[GaitBranch, Branch]:  # fmt: skip
    """The branch leaving the special point ``u`` of a hopper branch in ``parameter``: at a
    ``BP`` the crossing branch (both halves), at a ``PD`` the period-2 branch (a
    :class:`DoubledGaitBranch`, on which the PD point is a branch point: the new branch leaves
    along its Jacobian's second null vector, :func:`crossing_tangent`). Returns the problem the
    new branch solves and the branch; ``options`` go to :func:`switch_branch`."""
    if label not in ("BP", "PD"):
        raise InputError(f"branch switching: expected a BP or PD point, got {label or 'a regular point'}")
    map_options = map_options or {}
    problem = GaitBranch(hopper, parameter, speed, **map_options)
    point = evaluate_point(problem, np.asarray(u, dtype=float), None, 1.0, 0, tol)
    if point is None:
        raise InputError(f"branch switching: the {label} point is not a fixed point (or its map fails)")
    if label == "BP":
        return problem, switch_branch(problem, point, crossing_tangent(point), tol=tol, **options)
    doubled = DoubledGaitBranch(hopper, parameter, speed, **map_options)
    start = evaluate_point(doubled, point.u, None, 1.0, 0, tol)
    if start is None:
        r = doubled.residual(point.u)
        raise InputError(
            "branch switching: the PD point is not a fixed point of the two-step map on its energy level "
            f"(max|F| = {np.abs(r).max() if r is not None else float('inf'):.2g}, above {100 * tol:g})"
        )
    return doubled, switch_branch(doubled, start, crossing_tangent(start), tol=tol, both=False, **options)


def branch_rows(problem: GaitBranch, branch: Branch) -> list[dict]:
    """A tidy table of a hopper branch, one row per point: the parameter, the apex state by name,
    the multipliers (magnitude, real and imaginary parts; the energy one left out), the number
    outside the unit circle, the cycle's period, stance time, energy change and minimum vertical
    ground force with the time it is negative and the impact and liftoff losses (one recorded
    cycle), the speed mismatch and the passive-cycle verdict (as in
    ``find_gait``), the foot's clearance at the apex and the leg's margin to collapse (m), the
    label, Newton iterations and the residual."""
    layout = problem.hopper.layout
    rows = []
    for p in branch.points:
        x = problem.apex(p.u)
        m = problem.cycle(p.u)
        row = {
            "parameter": problem.parameter,
            "value": p.parameter,
            "label": p.label,
            "steps": problem.steps,
        }
        row.update({name: float(v) for name, v in zip(layout.section_names, x)})
        for i, mu in enumerate(p.multipliers):
            row[f"mu{i}_abs"], row[f"mu{i}_re"], row[f"mu{i}_im"] = (
                float(abs(mu)),
                float(mu.real),
                float(mu.imag),
            )
        row.update(
            unstable=p.unstable,
            stable=p.unstable == 0,
            period=m.period if m else float("nan"),
            stance_time=m.stance_time if m else float("nan"),
            energy_change=m.energy_change if m else float("nan"),
            speed_mismatch=m.speed_mismatch if m else float("nan"),
            passive=bool(m is not None and abs(m.speed_mismatch) <= DEFAULT_MAX_SPEED_MISMATCH),
            min_grf_z=m.min_grf_z if m else float("nan"),
            negative_grf_time=m.negative_grf_time if m else float("nan"),
            impact_loss=m.impact_loss if m else float("nan"),
            liftoff_loss=m.liftoff_loss if m else float("nan"),
            liftoff_stretch=m.liftoff_stretch if m else float("nan"),
            touchdown_slip=m.touchdown_slip if m else float("nan"),
            energy_multiplier_error=p.tests.get("EM", float("nan")),
            apex_clearance=p.tests.get("GR", float("nan")),
            collapse_margin=p.tests.get("LC", float("nan")),
            nit=p.nit,
            residual=p.residual,
        )
        rows.append(row)
    return rows
