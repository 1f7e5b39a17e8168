"""Condition a ProMP on via points and watch the distribution pass through them.

    python examples/python/condition.py [--out DIR]

Fits the LASA "Sshape" demonstrations, then conditions the distribution on a
via point at the middle and on a new end point (Paraschos et al. 2013): the
mean passes through both and the variance collapses there, while the rest
of the movement keeps the demonstrations' shape.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

import proguide

REPO = Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: a temporary one)")
    ap.add_argument("--fast", action="store_true", help="(no effect: this example is fast)")
    a = ap.parse_args()
    out = a.out or Path(tempfile.mkdtemp(prefix="proguide-condition-"))
    out.mkdir(parents=True, exist_ok=True)

    demos = proguide.read_demos(REPO / "data" / "lasa" / "Sshape.csv")
    promp = proguide.ProMP.fit(demos.trajectories, n_basis=12, steps=100)
    mean = promp.mean_trajectory()
    k = 50  # step 50 of 100 is at phase 50 / 99
    via = mean[k] + np.array([4.0, -3.0])
    end = np.array([2.0, 1.0])

    c = promp.condition_position(via, t=k / 99, y_cov=1e-4 * np.eye(2))
    c = c.condition_position(end, t=1.0, y_cov=1e-4 * np.eye(2))
    m, sd = c.mean_trajectory(), c.std_trajectory()
    print(f"via point {np.round(via, 2)} at phase {k / 99:.3f}: the mean passes at {np.round(m[k], 3)}, "
          f"standard deviation {np.round(sd[k], 3)} (before: {np.round(promp.std_trajectory()[k], 3)})")
    print(f"end point {np.round(end, 2)}: the mean ends at {np.round(m[-1], 3)}")
    assert np.linalg.norm(m[k] - via) < 0.05 and np.linalg.norm(m[-1] - end) < 0.05

    samples = c.sample_trajectories(200, seed=3)
    dist = np.linalg.norm(samples[:, k] - via, axis=1)
    print(f"200 samples pass within {dist.max():.3f} of the via point (median {np.median(dist):.3f})")

    path = out / "sshape_via.json"
    c.save(path)
    print(f"wrote {path} (e.g. proguide guide eval {path} --pos=-10,5)")


if __name__ == "__main__":
    main()
