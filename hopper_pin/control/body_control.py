"""Step-to-step control of a body's gait: inputs set at the section once per map period, the
section map's linearization at the gait, and the laws (LQR, deadbeat, passive).

The plant is the gait's section map ``s_{k+1} = P(s_k; u_k)`` (``maps.StrideMap``): each period
the inputs ``u_k``, registry parameters (an input may move several together, one value:
``left.attack,right.attack``), are set at the section, and the stride runs with the body at those
values. For the examples' massless legs an angle of attack is set while the leg is in the air:
it moves no mass and loads no spring, so it costs no work. At the gait's fixed point ``s*`` with
the nominal inputs ``u*`` (the body's values), ``A = DP`` is exact (``StrideMap.jacobian``) and
``B = dP/du`` central differences (one body per input at ``u* +- h``, ``h = eps max(1, |u|)``).

**The controlled directions.** Two kinds of directions of the section state are left to
themselves: the *trivial* ones, which the map's start projects away (multipliers
below :data:`~hopper_pin.gaits.body_gaits.TRIVIAL` in modulus: a touchdown or midstance section's
``z`` and the rates the impact projection fixes), and, for a conservative body (no impact loses
energy), the *family*: its gaits form a family along the energy, with one multiplier 1, and an
input that does no work cannot change the energy (the energy's gradient is the left eigenvector of
that multiplier, and ``dE B = 0``). An input that does work (a loaded spring's stiffness set at
midstance) can move the energy: the law still leaves it to itself, so the energy drifts by that
work, which the closed-loop run counts (the energy the inputs add at each section). Both are invariant subspaces of ``A``. The law acts on the
complementary invariant subspace (``V``, from the ordered real Schur form) through the
coordinates ``c = C (s - s*)`` of the projection along the dropped directions (``C V = I``,
``C U = 0``): ``A_c = C A V``, ``B_c = C B``, ``K = K_c C``. In the basis ``[V, U]`` the closed
loop ``A - B K`` is block triangular, so its multipliers are those of ``A_c - B_c K_c`` and the
dropped ones (1 and the zeros) unchanged: a perturbation of the energy leaves the body on the
neighbouring gait of its family, which the law holds as it holds this one (to first order).

Lengths in m, angles in rad, rates per s, energies in J; an input in its parameter's unit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from hopper_pin.control.inputs import default_bound
from hopper_pin.control.laws import place_near_zero
from hopper_pin.control.linear import Controllability, closed_loop_multipliers, controllability, dlqr
from hopper_pin.errors import InputError
from hopper_pin.gaits.body_gaits import TRIVIAL, BodyGait
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.maps.poincare import central_jacobian, parameter_steps
from hopper_pin.maps.stride_map import BodySection, ParameterMaps, StrideMap
from hopper_pin.model.body import Body
from hopper_pin.settings import DEFAULT_EPS, FD_ATOL, FD_RTOL, LQR_R

BODY_LAWS = ("lqr", "deadbeat", "passive")
"""The laws of a body's step-to-step control."""
FAMILY_TOL = 1e-5
"""A conservative gait's family multiplier is the one within this of 1."""


@dataclass(frozen=True)
class BodyInputs:
    """The inputs of a body's step-to-step control: each ``names[i]`` registry parameters joined
    by commas that move together (one value), set at the section once per map period, within
    ``bounds[i]`` (low, high, the parameters' unit: rad for an attack angle)."""

    names: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]

    @property
    def groups(self) -> tuple[tuple[str, ...], ...]:
        """Each input's registry parameters."""
        return tuple(tuple(name.split(",")) for name in self.names)

    @classmethod
    def parse(
        cls, body: Body, names: Sequence[str], bounds: Mapping[str, tuple[float, float]] | None = None
    ) -> BodyInputs:
        """The inputs ``names`` of ``body`` (``--input``; InputError naming the bad one) with
        ``bounds`` by input name where given, else :func:`~hopper_pin.control.default_bound`'s:
        an angle of attack or a rest angle within 0.3 rad of its value, a rest length within 10 %,
        anything else within a factor 2."""
        numeric = [k for k, p in body.parameters.items() if p.field != "law"]
        out, seen = [], set()
        for text in names:
            group = tuple(p.strip() for p in str(text).split(",") if p.strip())
            bad = [p for p in group if p not in numeric]
            if not group or bad:
                raise InputError(
                    f"--input {str(text)[:60]!r}: expected registry parameters of {body.source} (several, "
                    f"comma-separated, move together): {', '.join(numeric)}"
                )
            values = {float(body.value(p)) for p in group}
            if len(values) > 1:
                raise InputError(f"--input {','.join(group)}: parameters that move together need one value, got "
                                 f"{', '.join(f'{p} = {body.value(p)}' for p in group)}")  # fmt: skip
            if seen & set(group):
                raise InputError(f"--input {','.join(group)}: a parameter is in two inputs")
            seen |= set(group)
            out.append(",".join(group))
        if not out:
            raise InputError("--input: expected at least one registry parameter (e.g. front.attack)")
        given = dict(bounds or {})
        chosen = []
        for name in out:
            p = body.parameters[name.split(",")[0]]
            low, high = given.get(name) or default_bound(float(body.value(p.name)), p.unit, p.field)
            if not low < high:
                raise InputError(
                    f"--input {name}: its bounds ({low:g}, {high:g}) are empty; give --bound {name}=LOW:HIGH"
                )
            value = float(body.value(p.name))
            if not low <= value <= high:
                raise InputError(
                    f"--bound {name}={low:g}:{high:g}: the input's value at the gait, {value:g}, lies outside"
                )
            chosen.append((float(low), float(high)))
        return cls(tuple(out), tuple(chosen))

    def nominal(self, body: Body) -> np.ndarray:
        """The inputs' values in ``body``."""
        return np.array([float(body.value(group[0])) for group in self.groups])

    def values(self, u: np.ndarray) -> dict[str, float]:
        """Registry parameter -> value of the input vector ``u``."""
        return {p: float(v) for group, v in zip(self.groups, u) for p in group}

    def clip(self, u: np.ndarray) -> np.ndarray:
        low, high = np.array(self.bounds).T
        return np.clip(u, low, high)


class GaitPlant:
    """The section map of ``gait`` at input values, ``P(s; u)``: the body with the inputs
    ``u`` (``ParameterMaps.with_values``, the body itself at the nominal ``u``); the gait's section,
    feet down, symmetry and contact model, at the integrator's ``rtol`` and ``atol``, on the
    strides' engine ``backend`` (``StrideMap``'s: None or ``auto`` the compiled core where it
    imports, ``compiled``, ``python``)."""

    def __init__(self, body: Body, gait: BodyGait, inputs: BodyInputs, rtol: float = FD_RTOL,
                 atol: float = FD_ATOL, backend: str | None = None) -> None:  # fmt: skip
        self.body, self.gait, self.inputs = body, gait, inputs
        self.symmetry = Symmetry.parse(gait.symmetry, body) if gait.symmetry else None
        self.layout = BodySection(body, Section.parse(gait.section, body), frozenset(gait.mode))
        options = {"symmetry": self.symmetry, "contact": gait.contact, "rtol": rtol, "atol": atol,
                   "backend": backend}  # fmt: skip
        self.maps = ParameterMaps(self.layout, (), options)
        self.u = inputs.nominal(body)

    def at(self, u: np.ndarray) -> StrideMap | None:
        """The map with the inputs ``u``; None where the body refuses the values."""
        u = np.asarray(u, dtype=float)
        if np.array_equal(u, self.u):
            return self.maps.base
        return self.maps.with_values(self.inputs.values(u))

    def check_symmetry(self, u: np.ndarray) -> None:
        """InputError unless the half stride's relabeling still maps the body at ``u`` onto itself."""
        if self.symmetry is None:
            return
        P = self.at(u)
        try:
            Symmetry.parse(str(self.symmetry), P.body if P is not None else self.body)
        except InputError:
            raise InputError(
                f"--input {', '.join(self.inputs.names)}: the map is the half stride with the relabeling "
                f"{self.symmetry}, which these inputs break; move paired parameters together "
                "(e.g. left.attack,right.attack) or give --symmetry none"
            ) from None


@dataclass(frozen=True)
class BodyLinearization:
    """``s_{k+1} - s* = A (s_k - s*) + B (u_k - u*)`` at the gait ``x`` (section state, ``names``)
    with the inputs ``u``, and the controlled directions (module docstring): ``V`` (section size
    x k, orthonormal) and the coordinates ``C`` (k x section size) along the dropped ones; ``family``
    whether a conservative family's multiplier 1 is among those, ``trivial`` how many trivial
    ones; ``energy`` the gait's energy at the section (J)."""

    x: np.ndarray
    names: tuple[str, ...]
    inputs: BodyInputs
    u: np.ndarray
    A: np.ndarray
    B: np.ndarray
    V: np.ndarray
    C: np.ndarray
    family: bool
    trivial: int
    energy: float

    @property
    def A_controlled(self) -> np.ndarray:
        return self.C @ self.A @ self.V

    @property
    def B_controlled(self) -> np.ndarray:
        return self.C @ self.B

    @property
    def multipliers(self) -> np.ndarray:
        """The open loop's multipliers (eigenvalues of ``A``), largest first."""
        mu = np.linalg.eigvals(self.A)
        return mu[np.argsort(-np.abs(mu), kind="stable")]


def linearize_gait(plant: GaitPlant, eps: float = DEFAULT_EPS) -> BodyLinearization:
    """The linearization of ``plant`` at its gait (``A`` exact, ``B`` central differences with
    the steps ``eps max(1, |u|)``), and its controlled directions; InputError where the stride
    falls there or an input breaks the map's symmetry."""
    gait, u = plant.gait, plant.u
    x = np.asarray(gait.x, dtype=float)
    A = plant.maps.base.jacobian(x)
    if A is None:
        raise InputError(f"cannot linearize at the gait: its stride does not come back ({gait.message})")
    steps = parameter_steps(u, eps)
    for j, h in enumerate(steps):
        plant.check_symmetry(u + h * np.eye(len(u))[j])

    def at(v: np.ndarray) -> np.ndarray | None:
        P = plant.at(v)
        return None if P is None else P(x)

    B, j = central_jacobian(at, u, steps)
    if B is None:
        raise InputError(
            f"--input {plant.inputs.names[j]}: the stride from the gait falls at {u[j]:g} +- {steps[j]:g}"
        )
    V, C, family, trivial = controlled_directions(A, gait.conservative)
    return BodyLinearization(x, gait.names, plant.inputs, u.copy(), A, B, V, C, family, trivial, gait.energy)


def controlled_directions(A: np.ndarray, conservative: bool) -> tuple[np.ndarray, np.ndarray, bool, int]:
    """``(V, C, family, trivial)`` of the module docstring: the invariant subspace of ``A``
    without its trivial multipliers (modulus below ``TRIVIAL``) and, where ``conservative``, the
    family's multiplier 1 (InputError unless exactly one lies within :data:`FAMILY_TOL` of 1),
    and the coordinates of the projection onto it along them."""
    mu = np.linalg.eigvals(A)
    trivial = int(np.sum(np.abs(mu) < TRIVIAL))
    near = int(np.sum(np.abs(mu - 1.0) < FAMILY_TOL))
    if conservative and near != 1:
        raise InputError(
            f"the conservative gait has {near} multipliers within {FAMILY_TOL:g} of 1, expected its family's one"
        )

    def kept(re: float, im: float) -> bool:
        value = complex(re, im)
        return abs(value) >= TRIVIAL and not (conservative and abs(value - 1.0) < FAMILY_TOL)

    n = A.shape[0]
    _, Z, k = scipy.linalg.schur(A, output="real", sort=kept)
    _, W, _ = scipy.linalg.schur(A, output="real", sort=lambda re, im: not kept(re, im))
    V = Z[:, :k]
    C = np.linalg.inv(np.hstack((V, W[:, : n - k])))[:k]
    return V, C, conservative, trivial


@dataclass(frozen=True)
class BodyDesign:
    """A law on the controlled directions: ``kind``, the gain ``K`` (inputs x section size,
    ``u = u* - K (s - s*)``), the closed loop's multipliers (``multipliers``: of ``A - B K``,
    largest first, the dropped ones included; ``controlled``: of ``A_c - B_c K_c``), the Hautus
    test of ``(A_c, B_c)`` and, for ``lqr``, the weights ``q``, ``r`` (times the identity)."""

    kind: str
    K: np.ndarray
    multipliers: np.ndarray
    controlled: np.ndarray
    controllability: Controllability
    q: float | None = None
    r: float | None = None

    @property
    def spectral_radius(self) -> float:
        """The largest modulus among the controlled directions' closed-loop multipliers (0 if none)."""
        return float(np.abs(self.controlled).max()) if len(self.controlled) else 0.0


def design_gait_law(
    lin: BodyLinearization, kind: str = "lqr", q: float = 1.0, r: float = LQR_R
) -> BodyDesign:
    """``lqr`` (``Q = q I`` on the controlled coordinates, ``R = r I`` in the inputs' units;
    ``scipy.linalg.solve_discrete_are``), ``deadbeat`` (the controllable modes' multipliers placed
    within 1e-4 of 0, the others left; :func:`deadbeat_gain`) or ``passive`` (``K = 0``);
    InputError where the unreachable modes are not inside the unit circle (LQR, deadbeat) or
    ``kind`` is unknown. The Hautus test (``controllability``) takes ``B_c``'s columns scaled to
    unit length, so that its verdict does not depend on the inputs' units."""
    Ac, Bc = lin.A_controlled, lin.B_controlled
    k, m = Bc.shape
    scale = np.linalg.norm(Bc, axis=0)
    c = controllability(Ac, Bc / np.where(scale > 0, scale, 1.0))  # the test in no input's unit
    if kind not in BODY_LAWS:
        raise InputError(f"--controller {kind!r}: a body's laws are {', '.join(BODY_LAWS)}")
    if kind != "passive" and not c.stabilizable:
        raise InputError(f"{kind}: {c.message}")
    Kc = np.zeros((m, k))
    if kind == "lqr" and k:
        Kc, _ = dlqr(Ac, Bc, q * np.eye(k), r * np.eye(m))
    elif kind == "deadbeat" and k:
        Kc = deadbeat_gain(Ac, Bc)
    K = Kc @ lin.C
    return BodyDesign(
        kind, K, closed_loop_multipliers(lin.A, lin.B, K), closed_loop_multipliers(Ac, Bc, Kc), c,
        q if kind == "lqr" else None, r if kind == "lqr" else None,
    )  # fmt: skip


def deadbeat_gain(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The gain placing the multipliers of the controllable part of ``(A, B)`` within 1e-4 of 0
    (:func:`~hopper_pin.control.place_near_zero` on the Kalman decomposition: the range of
    ``[B, AB, ...]`` to ``tol`` relative, the inputs reduced to the range of ``B``'s rows); the
    uncontrollable modes keep their multipliers."""
    n = A.shape[0]
    blocks, M = [B], B
    for _ in range(n - 1):
        M = A @ M
        blocks.append(M)
    U, sv, _ = np.linalg.svd(np.hstack(blocks))
    Wc = U[:, : int(np.sum(sv > tol * sv[0]))] if sv[0] > 0 else U[:, :0]
    if not Wc.shape[1]:  # the inputs move nothing
        return np.zeros((B.shape[1], n))
    A11, B1 = Wc.T @ A @ Wc, Wc.T @ B
    _, sb, Vt = np.linalg.svd(B1)
    Vb = Vt[: int(np.sum(sb > tol * sb[0]))].T
    return Vb @ place_near_zero(A11, B1 @ Vb) @ Wc.T
