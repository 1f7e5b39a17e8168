"""Plan a joint trajectory for the 7-DoF arm around a cylinder.

    python examples/python/arm_plan.py [--fast]

Trains the arm task's mapping (paper §5.3: environment (x_p, y_p, x_g, y_g),
the cylinder and the target on the table), queries the tool-tip path for a
new environment, and turns it into joint positions for the KUKA iiwa 14 with
`Robot.ik` (tool 0.225 m beyond the flange, pointing down, 0.25 m above the
table), each step warm-started from the previous one; `Robot.fk` checks the
result and `Robot.rnea` gives the torques that hold each pose. Where the
inferred path passes closer than 0.10 m to the cylinder's axis (the task's
success test), PRO refines it first with the task's own objectives.
"""

import argparse

import numpy as np

import proguide
from proguide import objectives as O

HEIGHT, TOOL = 0.25, 0.225
START = [0.45, -0.30]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="a short refinement loop (for CI)")
    a = ap.parse_args()

    if a.fast:
        mapping = proguide.train("arm", iterations=20, seed=0, held_out=10, switch_trials=2)
    else:
        mapping = proguide.train("arm", seed=0)
    s = mapping.summary
    print(f"arm mapping: {len(mapping)} environments, {s['solved']} of {s['inferences']} refinements solved, "
          f"held-out success {s['gpr_pro']['success_rate']:.2f}")

    env = [0.50, 0.10, 0.60, 0.30]  # cylinder at (0.50, 0.10), target (0.60, 0.30)
    promp = mapping.query(env)
    path = promp.mean_trajectory()  # (100, 2): the tool tip's x, y
    clearance = np.linalg.norm(path - env[:2], axis=1).min()
    if clearance < 0.10:
        # The arm task's objectives (paper §5.3): start, clearance (clipped at
        # 0.2 m) and end, each plus the mean distance to the direct path.
        d = O.DirectPath(START, env[2:])
        objs = [
            O.Start(START, name="o1").plus(1.0, d),
            O.Clearance(env[:2], clip=0.2, name="o2").plus(1.0, d),
            O.End(env[2:], name="o3").plus(1.0, d),
        ]
        r = proguide.optimize(promp, objs, beta=200.0, samples=100, iterations=100, seed=0, sigma_rel2=1e-6)
        print(f"inferred path passes {clearance:.3f} m from the cylinder's axis: refined by PRO in {r.iterations} iterations")
        path = r.promp.mean_trajectory()
    robot = proguide.Robot.builtin("iiwa14")
    q = np.array([0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0])
    joints, worst = [], 0.0
    for xy in path:
        sol = robot.ik([xy[0], xy[1], HEIGHT], q0=q, tool_length=TOOL, tool_down=True)
        q = sol.q
        tip = robot.fk(q, tool_length=TOOL)
        worst = max(worst, float(np.linalg.norm(tip[:3, 3] - [xy[0], xy[1], HEIGHT])))
        joints.append(q)
    joints = np.array(joints)
    clearance = np.linalg.norm(path - env[:2], axis=1).min()
    print(f"path from {np.round(path[0], 3)} to {np.round(path[-1], 3)}, closest to the cylinder's axis {clearance:.3f} m")
    print(f"IK along the path: worst tool-tip error {worst:.2e} m, largest joint step "
          f"{np.abs(np.diff(joints, axis=0)).max():.3f} rad, within the limits: "
          f"{bool(np.all((joints >= robot.lower) & (joints <= robot.upper)))}")
    tau = robot.rnea(joints[50], np.zeros(7), np.zeros(7))
    print(f"holding torques half-way (N m): {np.round(tau, 2)}")
    assert worst < 1e-3


if __name__ == "__main__":
    main()
