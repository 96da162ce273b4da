"""The core's recorded integration as solve_ivp's dense output (scipy's own objects around the
core's DOP853 coefficients), for the hoppers' and the bodies' engines alike."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from scipy.integrate import OdeSolution
from scipy.integrate._ivp.rk import Dop853DenseOutput


def dense_piece(ts, t_old, t_new, y_old, F) -> SimpleNamespace:
    """A piece of the core's recorded integration as solve_ivp's result has it: ``t`` (the solver's
    points) and ``sol``, scipy's own ``OdeSolution`` of ``Dop853DenseOutput`` around the core's
    coefficients (None without a step); ``steps`` the coefficients themselves."""
    parts = [Dop853DenseOutput(a, b, y0, f.reshape(7, -1)) for a, b, y0, f in zip(t_old, t_new, y_old, F)]
    sol = OdeSolution(ts, parts) if parts else None
    return SimpleNamespace(t=np.array(ts), sol=sol, steps=(t_old, t_new, y_old, F))
