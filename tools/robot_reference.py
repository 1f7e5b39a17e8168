#!/usr/bin/env python3
"""Reference kinematics and dynamics for proguide's robot tests, from Pinocchio.

Writes crates/proguide/tests/fixtures/robot/<name>.json with the tip pose, the
geometric Jacobian (LOCAL_WORLD_ALIGNED at the tip frame: linear rows first, at
the tip origin, in the base frame), RNEA torques and the CRBA mass matrix at
random configurations, velocities and accelerations.

The model is the serial chain from the URDF root to the tip link: the URDF is
cut down to the links on that path (and the joints between them) before
Pinocchio reads it, so links past the tip (the Panda's hand and fingers when the
tip is panda_link8) are excluded, as in proguide. Pinocchio folds fixed joints
itself (it appends their inertia to the parent body).

    pip install pin        # Pinocchio 3.x or later
    python3 tools/robot_reference.py
"""

import json
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "crates", "proguide", "tests", "fixtures", "robot")

CASES = [
    # (fixture name, URDF, tip link, seed)
    ("iiwa14", "data/robots/kuka_iiwa14.urdf", "lbr_iiwa_link_7", 1),
    ("panda", "data/robots/franka_panda.urdf", "panda_link8", 2),
    # Through two fixed joints (link7 -> link8 -> hand, rotated -45 deg about z):
    # checks the folding of fixed joints' transforms and inertias.
    ("panda_hand", "data/robots/franka_panda.urdf", "panda_hand", 3),
]
SAMPLES = 20


def chain_urdf(path, tip):
    """The URDF text reduced to the links and joints from the root to `tip`."""
    tree = ET.parse(path)
    robot = tree.getroot()
    joints = {j.find("child").get("link"): j for j in robot.findall("joint")}
    keep_links, keep_joints = {tip}, set()
    at = tip
    while at in joints:
        j = joints[at]
        keep_joints.add(j.get("name"))
        at = j.find("parent").get("link")
        keep_links.add(at)
    for el in list(robot):
        if el.tag == "link" and el.get("name") not in keep_links:
            robot.remove(el)
        elif el.tag == "joint" and el.get("name") not in keep_joints:
            robot.remove(el)
        elif el.tag in ("transmission", "gazebo"):
            robot.remove(el)
    return ET.tostring(robot, encoding="unicode"), at


def main():
    os.makedirs(OUT, exist_ok=True)
    for name, rel, tip, seed in CASES:
        xml, base = chain_urdf(os.path.join(ROOT, rel), tip)
        model = pin.buildModelFromXML(xml)
        data = model.createData()
        assert model.nq == model.nv, "continuous joints would need (cos, sin) handling"
        fid = model.getFrameId(tip)
        joint_names = [model.names[i] for i in range(1, model.njoints)]
        lower = model.lowerPositionLimit.copy()
        upper = model.upperPositionLimit.copy()
        rng = np.random.default_rng(seed)
        samples = []
        for _ in range(SAMPLES):
            q = rng.uniform(lower, upper)
            qd = rng.uniform(-2.0, 2.0, model.nv)
            qdd = rng.uniform(-5.0, 5.0, model.nv)
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            tip_pose = data.oMf[fid]
            jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            tau = pin.rnea(model, data, q, qd, qdd).copy()
            h = pin.rnea(model, data, q, qd, np.zeros(model.nv)).copy()
            mass = pin.crba(model, data, q).copy()
            mass = np.triu(mass) + np.triu(mass, 1).T  # crba fills the upper triangle
            samples.append(
                {
                    "q": q.tolist(),
                    "qd": qd.tolist(),
                    "qdd": qdd.tolist(),
                    "tip_position": tip_pose.translation.tolist(),
                    "tip_rotation": tip_pose.rotation.tolist(),
                    "jacobian": jac.tolist(),
                    "tau": tau.tolist(),
                    "bias": h.tolist(),
                    "mass": mass.tolist(),
                }
            )
        doc = {
            "robot": name,
            "urdf": rel,
            "base": base,
            "tip": tip,
            "joints": joint_names,
            "gravity": model.gravity.linear.tolist(),
            "generator": f"tools/robot_reference.py, pinocchio {pin.__version__}, numpy {np.__version__}",
            "samples": samples,
        }
        path = os.path.join(OUT, f"{name}.json")
        with open(path, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
        print(f"{path}: {len(samples)} samples, {model.nv} joints, tip {tip}", file=sys.stderr)


if __name__ == "__main__":
    main()
