"""
Keep an unstable gait hopping
=============================

The UTCS gait is strongly unstable. Step-to-step control changes the spring rests once per step
(at apex, and within the step at touchdown and at the bottom of the stance) to bring the hopper
back to the cycle. Here LQR with its updates within the step (``lqr-within``, the default of
``hopper stabilize``) keeps it hopping over 1 cm of ground noise, where the passive gait falls
within a few hops. The command is ``hopper stabilize --model utcs --hops 1000 --ground-noise
0.01``; this short form runs 30 hops.
"""

import matplotlib.pyplot as plt
import numpy as np

import hopper_pin as hp
from hopper_pin.control import design, ground_profile, linearized, run_closed_loop

hopper = hp.load("utcs")
gait = hp.find_gait(hopper, 5.0, analysis="fixed_point")

# %%
# Design
# ------
# ``linearized`` finds the controlled cycle (the whole state comes back, the energy balanced by
# an input within the step) and the step map's ``A`` and ``B`` there; ``design`` makes the law.
lin = linearized(hopper, gait.x)
law = design(lin, "lqr-within")
print("inputs:", lin.inputs.names)
print(f"closed-loop spectral radius {law.spectral_radius:.3f}")

# %%
# Run over uneven ground
# ----------------------
# Independent normal ground heights (standard deviation 1 cm) at every touchdown.
ground = ground_profile(30, 0.01, seed=0)
run = run_closed_loop(hopper, lin, law.law, ground)
print(f"survived {run.survived} of {run.hops} hops; fall: {run.fall}")

fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
apexes = np.asarray(run.apexes)
ax.plot(apexes[:, 0], "o-", label="apex height z")
ax.axhline(lin.cycle.x[0], color="k", lw=0.8, label="the cycle's")
ax.set_xlabel("hop")
ax.set_ylabel("m")
ax.legend()
