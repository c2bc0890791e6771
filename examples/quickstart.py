"""smqt quick start: a model, its dynamics, an allocation, a controller, and a closed-loop run.

    .venv/bin/python examples/quickstart.py
"""

import numpy as np

import smqt

# 1. A model: three quadrotors at 120 deg (Fig. 1 / Fig. 7 of the paper).
model = smqt.Model.preset("s3qt")
print(model, "rank B =", model.actuation().rank, "force closure:", model.force_closure()["holds"])

# 2. Reduced dynamics (eq. 4) at a tilted attitude: xi_dot = [x0_ddot (world); omega0_dot (tool)].
R0 = smqt.rotation_from_rpy(0.1, 0.0, 0.0)
gammas = np.tile([0.0, 0.0, 8.0], (model.n, 1))  # thrusts, tool frame (N)
print("xi_dot =", model.forward_dynamics(R0, np.zeros(3), gammas))

# 3. Allocation (SOCP 6-7): hold the tool and push 5 N north.
weight = model.mass_total * model.g
alloc = smqt.allocate(model, force=[5.0, 0.0, weight], moment=[0.0, 0.0, 0.0])
print("allocation:", alloc.status, "thrusts |Gamma_i| =", alloc.thrusts.round(2), "N")

# 4. The Theorem 2 controller: a desired wrench for a tip 10 cm off its reference.
ctl = smqt.S3qtController(model)
state = smqt.ToolState(position=[0.1, 0.0, -1.0])
ref = smqt.Reference(tip_position=np.array([0.0, 0.0, -1.0]) + model.tip)
wrench, diag = ctl.update(state, ref)
print("wrench [F; M] =", wrench.round(3), "V =", round(diag.lyapunov, 4))

# 5. A closed-loop run (rapier multibody plant) of a built-in scenario.
run = smqt.run("s3qt-pose", duration=3.0)
print(run, "max swing", np.degrees(run.metrics["swing_max"]).round(1), "deg")
