"""How far Fetch's fingers open per 0.04 s step under a command a (ctrl = q + a).

The scene XML with plain MuJoCo at the reference's 0.002 s x 20. From the
repository root: MUJOCO_GL=disable python benchmarks/logs/2026-12-17-dense-toy/fetch_finger_response.py
"""

import mujoco
import numpy as np

m = mujoco.MjModel.from_xml_path("xml/fetch_pick_and_place.xml")
m.opt.timestep = 0.002
n_sub = 20
joint = m.joint("r_gripper_finger_joint")
qadr = [m.jnt_qposadr[m.joint(f"{s}_gripper_finger_joint").id] for s in "lr"]
act = [m.actuator(f"{s}_gripper_finger_joint").id for s in "lr"]
dof = m.jnt_dofadr[joint.id]
print("finger armature, damping:", m.dof_armature[dof], m.dof_damping[dof])
for a in (0.01, 0.04, 0.1, 0.2, 1.0):
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    path = []
    for _ in range(6):
        d.ctrl[act] = np.clip(d.qpos[qadr] + a, 0, 0.2)
        for _ in range(n_sub):
            mujoco.mj_step(m, d)
        path.append(d.qpos[qadr[0]])
    print(f"a=+{a}: left finger opening after steps 1..6 (m):", np.round(path, 4))
