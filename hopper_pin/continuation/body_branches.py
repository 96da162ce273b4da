"""A body's gait followed through a registry parameter: the branch problem of the stride map.

``F(z, lam) = (P_lam(s) - s)`` on the unknown section coordinates ``z`` (the section state
without the fixed ones, ``gaits/body_gaits.py``), ``lam`` the parameter (``ground.slope``,
``left_leg.stiffness``, ...). Its Jacobian ``[F_z | F_lam]``: ``F_z`` exact (the variational
equations with saltation matrices, ``StrideMap.jacobian``) or by central differences, ``F_lam``
by central differences (two strides). The multipliers are the nontrivial eigenvalues of the whole section map's Jacobian (those of
modulus below ``TRIVIAL`` are the section's own); on a conservative body the one nearest 1 is
its family's: it is left out of them and reported as the energy multiplier, whose distance from 1
bounds the others' accuracy (``continuation/engine.py``'s ``EM``).

A change of the footfall sequence between two points is labelled ``FS`` at the first point after
it (a discrete change: not located).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from hopper_pin.continuation.engine import STEP_TOLERANCE as EXACT_STEP_TOLERANCE
from hopper_pin.continuation.engine import Branch
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.gaits.body_gaits import TRIVIAL, SectionEquations, footfalls, with_parameter_column
from hopper_pin.gaits.gait_names import gait_name
from hopper_pin.hybrid.body_events import Stride
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.maps.poincare import central_jacobian
from hopper_pin.maps.stride_map import BodySection, ParameterMaps, StrideMap
from hopper_pin.model.body import Body
from hopper_pin.settings import BODY_MAX_MISMATCH, DEFAULT_EPS, DEFAULT_MONODROMY

STEP_TOLERANCE = 1e-7
"""The corrector's bound on the error left in the unknowns with ``method="fd"``: the central
differences' Jacobian, noisy near a branch point, cannot take a step much below this
(``continuation/engine.py``; the exact Jacobian keeps the engine's own)."""
CONSERVED = 1e-9
"""Relative energy change per period below which a body counts as conservative (a family)."""


class BodyBranch:
    """The branch problem of a body's gait in ``parameter``, on the section ``section`` with the
    feet ``mode`` down, the ``symmetry`` (or None) and the section coordinates ``fix`` held.

    Parameters
    ----------
    body : Body
    parameter : str
        A numeric registry parameter, or several with one value, comma-separated, that move
        together (``left_leg.stiffness,right_leg.stiffness``).
    section, mode, symmetry, fix
        As :func:`~hopper_pin.gaits.find_body_gait` takes them.
    contact : str
        ``unilateral`` or ``bilateral``.
    rtol, atol : float
        solve_ivp's tolerances of the maps.
    eps : float
        The central differences' relative step.
    method : str
        ``variational`` (the exact ``F_z`` and monodromy, default) or ``fd``.
    backend : str, optional
        The strides' engine: ``python``, ``compiled`` or ``auto`` (None: compiled where it imports).
    """

    def __init__(self, body: Body, parameter: str, section: str, mode: frozenset[str], symmetry: str | None,
                 fix: Mapping[str, float], *, contact: str = "unilateral", rtol: float = 1e-10, atol: float = 1e-12,
                 eps: float = DEFAULT_EPS, method: str = DEFAULT_MONODROMY,
                 backend: str | None = None) -> None:  # fmt: skip
        self.parameters = tuple(p.strip() for p in parameter.split(","))
        values = {body.value(p) for p in self.parameters}
        if any(isinstance(v, str) for v in values) or len(values) != 1:
            raise HopperModelError(
                f"--param {parameter}: expected numeric parameters with one value (they move together), got {values}"
            )
        self.body, self.parameter = body, parameter
        self.section = Section.parse(section, body)
        self.mode = frozenset(mode)
        self.symmetry = None if symmetry is None else Symmetry.parse(symmetry, body)
        self.layout = BodySection(body, self.section, self.mode)
        self.equations = SectionEquations(self.layout, fix, np.zeros(self.layout.size))
        self.size = self.equations.size
        self.options = {"contact": contact, "rtol": rtol, "atol": atol, "backend": backend}
        self.eps, self.method = eps, method
        self.step_tolerance = STEP_TOLERANCE if method == "fd" else EXACT_STEP_TOLERANCE
        self._maps = ParameterMaps(self.layout, self.parameters, {"symmetry": self.symmetry, **self.options})
        self._stride: tuple[bytes, StrideMap | None, Stride | None] | None = None
        self._eig: tuple[bytes, tuple[np.ndarray, complex | None] | None] | None = None
        self._mono: tuple[bytes, np.ndarray | None] | None = None
        if self.symmetry is not None:
            self._check_symmetry(values.pop())

    def start(self, x: np.ndarray) -> np.ndarray:
        """``u = (z, lam)`` of the section state ``x`` at the body's own parameter value."""
        z = np.asarray(x, dtype=float)[self.equations.unknown]
        return np.append(z, float(self.body.value(self.parameters[0])))

    def state(self, u: np.ndarray) -> np.ndarray:
        """The whole section state of ``u``."""
        return self.equations.state(u[:-1])

    def stride_map(self, lam: float) -> StrideMap | None:
        """The stride map at the parameter value ``lam`` (None where the value is not allowed)."""
        return self._maps.at(lam)

    def residual(self, u: np.ndarray) -> np.ndarray | None:
        P = self.stride_map(u[-1])
        if P is None:
            return None
        return self.equations.residual(P, self.state(u))

    def jacobian(self, u: np.ndarray) -> np.ndarray | None:
        u = np.asarray(u, dtype=float)
        steps = [self.eps * max(1.0, abs(v)) for v in u]
        if self.method == "fd":
            return central_jacobian(self.residual, u, steps)[0]
        G = self.state_jacobian(u)
        return None if G is None else with_parameter_column(G, self.residual, u, steps[-1])[0]

    def state_jacobian(self, u: np.ndarray) -> np.ndarray | None:
        """``F_z`` alone (the atlas's corrector at a fixed parameter needs no more), by the
        problem's method."""
        u = np.asarray(u, dtype=float)
        P = self.stride_map(u[-1])
        D = None if P is None else self.monodromy(P, self.state(u), u[-1])
        return None if D is None else self.equations.jacobian(P, self.state(u), D)

    def monodromy(self, P: StrideMap, x: np.ndarray, lam: float) -> np.ndarray | None:
        """The section map's Jacobian at ``x`` (the map ``P`` at the parameter ``lam``) by the
        problem's method; the last one kept (a point's corrector and its multipliers share it)."""
        key = np.append(np.asarray(x, dtype=float), lam).tobytes()
        if self._mono is None or self._mono[0] != key:
            if self.method == "fd":
                D = central_jacobian(P, x, [self.eps * max(1.0, abs(v)) for v in x])[0]
            else:
                D = P.jacobian(x)
            self._mono = (key, D)
        return self._mono[1]

    def _check_symmetry(self, value: float) -> None:
        """InputError where the relabeling is no symmetry of the body once the parameter moves
        (``left_leg.mass`` alone under ``left=right``): checked a little way off its value."""
        moved = None
        for probe in (value * 1.1 + 0.01, value * 0.9 - 0.01):
            try:
                moved = self.body.with_parameters(dict.fromkeys(self.parameters, repr(probe)))
                break
            except HopperModelError:
                continue
        if moved is None:  # the parameter cannot move near its value: nothing to continue there
            return
        try:
            self.symmetry.check(moved)
        except InputError:
            raise InputError(
                f"--param {self.parameter}: moving it breaks the symmetry {self.symmetry} (the relabeled body "
                "differs); move the paired parameters together (comma-separated) or give --symmetry none"
            ) from None

    def _eigen(self, u: np.ndarray) -> tuple[np.ndarray, complex | None] | None:
        key = np.asarray(u, dtype=float).tobytes()
        if self._eig is None or self._eig[0] != key:
            P = self.stride_map(u[-1])
            x = self.state(u)
            D = None if P is None else self.monodromy(P, x, float(u[-1]))
            value = None
            if D is not None:
                mu = np.linalg.eigvals(D)
                mu = mu[np.abs(mu) >= TRIVIAL]
                family = None
                if self.conservative(u):
                    k = int(np.argmin(np.abs(mu - 1.0)))
                    family, mu = complex(mu[k]), np.delete(mu, k)
                value = (mu, family)
            self._eig = (key, value)
        return self._eig[1]

    def stride_at(self, u: np.ndarray) -> tuple[StrideMap | None, Stride | None]:
        """The map at ``u``'s parameter and the stride from ``u``'s section state (the last one
        kept: the point's measures share it)."""
        key = np.asarray(u, dtype=float).tobytes()
        if self._stride is None or self._stride[0] != key:
            P = self.stride_map(u[-1])
            self._stride = (key, P, None if P is None else P.stride(self.state(u)))
        return self._stride[1], self._stride[2]

    def conservative(self, u: np.ndarray) -> bool:
        """Whether the body keeps its energy over a period at ``u`` (no impact losses)."""
        P, stride = self.stride_at(u)
        if stride is None or stride.fall is not None:
            return False
        e0 = P.dyn.energy(stride.y0)
        return abs(P.dyn.energy(stride.y1) - e0) <= CONSERVED * max(1.0, abs(e0))

    def multipliers(self, u: np.ndarray) -> np.ndarray | None:
        eig = self._eigen(u)
        return None if eig is None else eig[0]

    def energy_multiplier(self, u: np.ndarray) -> complex | None:
        eig = self._eigen(u)
        return None if eig is None else eig[1]

    def closure(self, u: np.ndarray) -> float:
        """``max|P(s) - s|`` over the whole section state at ``u`` (inf where it falls): the held
        coordinates' dropped equations included."""
        P, stride = self.stride_at(u)
        out = None if stride is None else P.end_state(stride)
        return np.inf if out is None else float(np.abs(out - self.state(u)).max())

    def footfall_sequence(self, u: np.ndarray) -> tuple[str, str]:
        """The gait's name and footfall sequence at ``u`` (``("", "")`` where the stride falls or
        ends in another contact mode than the section's)."""
        P, stride = self.stride_at(u)
        if stride is None or P.end_state(stride) is None:
            return "", ""
        f = footfalls(P.body, stride, self.symmetry)
        return gait_name(f), f.sequence


def label_footfall_changes(problem: BodyBranch, branch: Branch) -> Branch:
    """``branch`` with ``FS`` at every point whose footfall sequence differs from the point
    before (where it has no label of its own)."""
    points, before = [], None
    for p in branch.points:
        now = problem.footfall_sequence(p.u)[1]
        if before is not None and now != before and not p.label:
            p = replace(p, label="FS")
        points.append(p)
        before = now
    return Branch(points, branch.message)


def body_branch_rows(problem: BodyBranch, branch: Branch) -> list[dict]:
    """A tidy table of a body's branch, one row per point: the parameter, the section state by
    name, the multipliers (magnitude, real and imaginary parts; a family's left out), the number
    outside the unit circle, the gait's name and footfall sequence, whether the whole section
    state comes back (``closure``, ``periodic``), the label, Newton iterations and the residual."""
    rows = []
    for p in branch.points:
        name, sequence = problem.footfall_sequence(p.u)
        row = {"parameter": problem.parameter, "value": p.parameter, "label": p.label}
        row.update({n: float(v) for n, v in zip(problem.layout.names, problem.state(p.u))})
        for i, mu in enumerate(p.multipliers):
            row[f"mu{i}_abs"], row[f"mu{i}_re"], row[f"mu{i}_im"] = (
                float(abs(mu)),
                float(mu.real),
                float(mu.imag),
            )
        closure = problem.closure(p.u)
        row.update(unstable=p.unstable, stable=p.unstable == 0, gait=name, footfalls=sequence, closure=closure,
                   periodic=closure <= BODY_MAX_MISMATCH,
                   energy_multiplier_error=p.tests.get("EM", float("nan")), nit=p.nit, residual=p.residual)  # fmt: skip
        rows.append(row)
    return rows
