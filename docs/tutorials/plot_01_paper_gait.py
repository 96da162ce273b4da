"""
The paper's gait, and a look at it
==================================

Find the passive limit cycle of UTCS (the paper's upright trunk with a cubic hip spring) at
5 m/s, read its fixed point and eigenvalues, and look at one period of it. On the command line
the same is ``hopper find-gait --model utcs``, and ``hopper view --model utcs`` plays it in the
browser (Meshcat).
"""

import matplotlib.pyplot as plt

import hopper_pin as hp
from hopper_pin.viz import gait_table, phase_portraits, trajectories_figure


def show(fig):
    """Hand a figure made off-screen (hopper-pin's figures are plain matplotlib Figures) to pyplot."""
    manager = plt.figure().canvas.manager
    manager.canvas.figure = fig
    fig.set_canvas(manager.canvas)


# %%
# The model and the search
# ------------------------
# ``hp.load`` takes a bundled model's name or a ``.urdf`` / ``.urdf.xacro`` path. The paper's
# tables were computed with a 5 cm foot, so that is set as an override. ``find_gait`` starts
# from the guess stored in the robot file and runs Newton's method on the apex return map; with
# the default analysis it also computes the exact monodromy and the cycle's measures.
hopper = hp.load("utcs", overrides={"foot.radius": 0.05})
print(hopper.layout.section_names)
result = hp.find_gait(hopper, speed=5.0)
print(result.message)

# %%
# The report ``hopper find-gait`` prints: the fixed point in the paper's Table II layout, the
# eigenvalues of the monodromy matrix (Table III), the energy lost per cycle, the ground force.
print(gait_table(result))

# %%
# One period
# ----------
# Simulate one step from the fixed point, recorded, and draw the paper's phase portraits and the
# coordinates over the cycle (stance shaded).
dyn = hp.PinocchioDynamics(hopper)
one = hp.simulate(dyn, result.x, steps=1, record=True)
show(phase_portraits(one, dyn, "UTCS, 5 cm foot"))
show(trajectories_figure(one, dyn, "UTCS, 5 cm foot"))

# %%
# The cycle is unstable (the largest eigenvalue is far outside the unit circle), so a
# simulation from a slightly wrong state falls after a few steps:
run = hp.simulate(dyn, result.x, steps=20)
print(run.message)
