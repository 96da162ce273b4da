"""
A gait through speed, and its special points
============================================

Follow the CHLS gait (centred hip, linear spring) from 5 m/s down in speed by pseudo-arclength
continuation, and locate the special points on the way: here the period doubling (``PD``). The
command is ``hopper continue --model chls --param speed``; this short form takes few points.
"""

import matplotlib.pyplot as plt

import hopper_pin as hp
from hopper_pin.continuation import GaitBranch, branch_rows, continue_branch
from hopper_pin.viz import branch_figure, multipliers_figure

hopper = hp.load("chls")
start = hp.find_gait(hopper, 5.0, analysis="fixed_point")
problem = GaitBranch(hopper, "speed")

# %%
# Continue
# --------
# Steps of up to 0.5 m/s, downwards, at most 20 points (the command's default is 200 each way).
branch = continue_branch(problem, problem.start(start.x), direction=-1, ds=0.2, ds_max=0.5, max_points=20)
rows = branch_rows(problem, branch)
print(branch.message)
for row in rows:
    if row["label"]:
        print(f"{row['label']} at {row['value']:.5f} m/s")

# %%
# The branch diagram (unstable points dashed) and the multipliers' magnitudes.
for fig in (branch_figure(rows, "speed", "CHLS"), multipliers_figure(rows, "speed", "CHLS")):
    manager = plt.figure().canvas.manager
    manager.canvas.figure = fig
    fig.set_canvas(manager.canvas)
