# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     name: python3
# ---

# %% [markdown]
# # Tutorial 2: a tolerance study of a robot from URDF
#
# A UR5 arm (its URDF from ros-industrial, `examples/robots/ur5.urdf`) sweeps its tool
# through a 2 s arc. Two link lengths carry machining tolerances (the z offsets of the
# elbow and wrist-1 joint origins: the upper arm and the forearm) and two encoders have
# zero offsets of a few hundredths of a degree. How far off is the tool point, how much
# of that is each tolerance, and what torque margin does a heavier payload call for?
#
# Everything goes through the public API: `mbuq.load` reads the problem file, which names
# the URDF and the uncertain URDF quantities (`[robot.uncertain]`, with `nominal` for the
# URDF's value); `mbuq.propagate` runs intrusive Galerkin PCE.
#
# Run it with `python docs/tutorials/02_robot_tolerances.py` (needs
# `pip install -e '.[plot]'`). The figure goes to the folder named by `MBUQ_TUTORIAL_OUT`
# (default: a new temporary folder); the script prints where.

# %%
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import mbuq

try:
    HERE = Path(__file__).resolve().parent
except NameError:  # in a notebook (jupytext): started in docs/tutorials/
    HERE = Path.cwd()
EXAMPLES = HERE.parents[1] / "examples"
OUT = Path(os.environ.get("MBUQ_TUTORIAL_OUT") or tempfile.mkdtemp(prefix="mbuq-tutorial-"))
OUT.mkdir(parents=True, exist_ok=True)

# %% [markdown]
# ## 1. The problem file
#
# Its `[robot]` section names the URDF and the frame to report (`tool0`, the flange); its
# `[robot.uncertain]` section makes two joint origins random, and `[coordinates]` drives
# every joint (the encoder offsets `dq2`, `dq3` are ordinary parameters added to two of
# the joint angles).

# %%
problem = mbuq.load(EXAMPLES / "ur5_tolerances.toml")
print(problem.kind, problem.random_variable_names)
print((EXAMPLES / "ur5_tolerances.toml").read_text().split("[robot]")[1].split("[motion]")[0])

# %% [markdown]
# ## 2. Propagate: Galerkin at order 3, checked against Monte Carlo
#
# The result holds every quantity at the position, velocity and acceleration levels:
# here the tool point `tool0_x`, `tool0_y`, `tool0_z` in the base frame (m), and the two
# joints whose motion is random.

# %%
pce = mbuq.propagate(problem, "galerkin", order=3)
mc = mbuq.propagate(problem, "monte-carlo", samples=20_000, seed=2)
axes = ("x", "y", "z")
std = np.stack([pce["position"][f"tool0_{a}"].std for a in axes])          # (3, n_t), m
std_mc = np.stack([mc["position"][f"tool0_{a}"].std for a in axes])
print(f"galerkin {1e3 * pce.wall_time_s:.0f} ms, Monte Carlo {mc.wall_time_s:.1f} s; "
      f"largest std difference {1e6 * np.abs(std - std_mc).max():.2f} µm "
      f"(Monte Carlo's standard error of the std is about "
      f"{1e6 * np.max(mc['position']['tool0_z'].stderr_std):.2f} µm)")

# %% [markdown]
# ## 3. Which tolerance matters? Sobol indices of the tool point
#
# The total Sobol index of a variable is the share of the variance it causes, alone or
# with others; they come for free from the expansion's coefficients.

# %%
sobol = {name: np.mean([np.mean(pce["position"][f"tool0_{a}"].sobol_total[name])
                        for a in axes]) for name in problem.random_variable_names}
for name, share in sorted(sobol.items(), key=lambda item: -item[1]):
    print(f"  {name:<24} {share:.2f}")

# %% [markdown]
# ## 4. Figure: the tool point's spread along the arc, and where it comes from

# %%
fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
for k, a in enumerate(axes):
    left.plot(problem.time, 1e3 * std[k], label=f"{a} (galerkin)")
    left.plot(problem.time, 1e3 * std_mc[k], ":", color=f"C{k}")
left.set_xlabel("time [s]")
left.set_ylabel("std of the tool point [mm]")
left.legend(fontsize="small", title="dotted: Monte Carlo", title_fontsize="small")
names = list(sobol)
right.barh(names, [sobol[n] for n in names])
right.set_xlabel("total Sobol index (mean over x, y, z and time)")
right.set_xlim(0, 1)
fig.suptitle("UR5 tool point under joint-origin tolerances and encoder offsets",
             fontsize="medium")
fig.tight_layout()
figure = OUT / "02_robot_tolerances.png"
fig.savefig(figure, dpi=120)
print("figure:", figure)

# %% [markdown]
# ## 5. Torques: the same robot under computed-torque control
#
# `examples/ur5_nominal_ctc.toml` gives the UR5 an uncertain payload (2–4 kg at the
# flange) and forearm mass, and a controller built on the nominal values; M and N come
# from the URDF. The plant setting (the controller knows the true masses) has an exact
# motion, so Galerkin gives the torques' statistics at once; we ask for the shoulder-lift
# torque's 3-sigma band.

# %%
text = (EXAMPLES / "ur5_nominal_ctc.toml").read_text().replace(
    'controller_model = "nominal"', 'controller_model = "plant"')
control = mbuq.loads(text, source=str(EXAMPLES / "ur5_nominal_ctc.toml"))
torques = mbuq.propagate(control, "galerkin", order=2)["force"]["shoulder_lift_joint"]
peak = int(np.argmax(np.abs(torques.mean)))
print(f"shoulder lift torque at its peak: {torques.mean[peak]:.1f} ± "
      f"{3 * torques.std[peak]:.1f} N·m (3 sigma)")

# %% [markdown]
# ## 6. The number
#
# The last line is the largest standard deviation of the tool point over the arc, in
# millimetres: the tolerance stack's effect on the tool, about half a millimetre.

# %%
print(f"largest tool-point std over the arc: {1e3 * std.max():.3f} mm")
