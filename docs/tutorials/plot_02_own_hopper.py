"""
Your own hopper: edit a URDF
============================

Copy a bundled robot file, change it (a heavier trunk, a stiffer hip spring), and find the gait
of the new robot. The springs, the foot and the stored starting guesses are extension elements
of the URDF (``<hopper:spring>``, ``<hopper:foot>``, ``<hopper:guess>``); everything else is
plain URDF. On the command line: ``hopper find-gait --urdf my_hopper.urdf`` and
``hopper view --urdf my_hopper.urdf``.
"""

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib.pyplot as plt

import hopper_pin as hp
from hopper_pin.model import robots_dir
from hopper_pin.viz import energy_figure

# %%
# Edit the file
# -------------
# The trunk's mass and the hip spring's stiffness, changed in the XML with ElementTree.
NS = {"hopper": "urn:hopper-pin:1"}
ET.register_namespace("hopper", NS["hopper"])
tree = ET.parse(robots_dir() / "utcs.urdf")
trunk = tree.getroot().find("link[@name='trunk']/inertial/mass")
trunk.set("value", "14.0")  # kg, was 12
hip = tree.getroot().find("hopper:spring[@joint='hip']", NS)
hip.set("stiffness", "14.0")  # Nm/rad^3 (a cubic spring), was 10
path = Path(tempfile.mkdtemp()) / "my_hopper.urdf"
tree.write(path)

# %%
# Load it and search
# ------------------
# The loader checks the file (every problem is one line naming the element). The stored guesses
# were the original robot's; where they lead to no passive cycle the search scans symmetric apex
# states for starts.
mine = hp.load(path)
print({name: mine.value(name) for name in ("trunk.mass", "hip.stiffness")})
result = hp.find_gait(mine, speed=5.0)
print(result.message)
print("eigenvalues:", result.best.eigen.values[:2])

# %%
# The same change without editing the file: an override of the registry parameters.
same = hp.load("utcs", overrides={"trunk.mass": 14.0, "hip.stiffness": 14.0})
print(abs(hp.find_gait(same, 5.0, guess=result.x).x - result.x).max())

# %%
# Where the energy goes over one cycle: the impact at touchdown and the leg spring's energy
# reset at liftoff.
dyn = hp.PinocchioDynamics(mine)
fig = energy_figure(hp.simulate(dyn, result.x, steps=1, record=True), dyn, "my hopper")
manager = plt.figure().canvas.manager
manager.canvas.figure = fig
fig.set_canvas(manager.canvas)
