"""Optimize a ProMP with PRO for an objective written in Python.

    python examples/python/optimize_python_objective.py [--fast]

The LASA "Angle" movement passes through a region we now want to avoid: a
disc of radius 6 around (-24, 35), near the top of the stroke. A Python function computes, for a whole
batch of sampled trajectories (S, steps, D), how deep each one goes into the
disc; PRO (Ewerton et al. 2019, Algorithm 2) optimizes it together with the
built-in start and end objectives, which keep the movement's ends in place.
"""

import argparse

import numpy as np

import proguide
from proguide import objectives as O
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CENTER, RADIUS = np.array([-24.0, 35.0]), 6.0


def intrusion(trajectories: np.ndarray) -> np.ndarray:
    """How far each trajectory goes into the disc (0 when it stays out)."""
    d = np.linalg.norm(trajectories - CENTER, axis=2)  # (S, steps)
    return np.maximum(RADIUS - d, 0.0).max(axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="fewer iterations (for CI)")
    ap.add_argument("--out", type=Path, default=None, help="write the optimized ProMP here (a .json file)")
    a = ap.parse_args()

    demos = proguide.read_demos(REPO / "data" / "lasa" / "Angle.csv")
    promp = proguide.ProMP.fit(demos.trajectories, n_basis=10, steps=100)
    mean = promp.mean_trajectory()
    print(f"before: the mean goes {intrusion(mean[None])[0]:.2f} into the disc")

    result = proguide.optimize(
        promp,
        [O.Start(mean[0]), proguide.objectives.Custom(intrusion, name="disc"), O.End(mean[-1])],
        beta=2.0,
        samples=100,
        iterations=40 if a.fast else 200,
        seed=0,
    )
    opt = result.promp.mean_trajectory()
    print(f"PRO: {result.iterations} iterations ({'converged' if result.converged else 'iteration limit'})")
    for name, v in zip(result.names, result.trace_mean[-1]):
        print(f"  {name:>6}: {v:.3f} on the optimized mean (first iteration {result.trace_mean[0][result.names.index(name)]:.3f})")
    print(f"after: the mean goes {intrusion(opt[None])[0]:.3f} into the disc; "
          f"start moved {np.linalg.norm(opt[0] - mean[0]):.3f}, end moved {np.linalg.norm(opt[-1] - mean[-1]):.3f}")
    assert intrusion(opt[None])[0] < 0.5 * intrusion(mean[None])[0]
    if a.out:
        result.promp.save(a.out)
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
