"""Fit a ProMP to the LASA handwriting demonstrations and look at it.

    python examples/python/fit_lasa.py [--shape Angle] [--out DIR]

Reads data/lasa/<shape>.csv (7 human demonstrations, 1000 samples each),
fits a ProMP with 10 basis functions per DoF, prints where the mean starts
and ends and how much the demonstrations spread, draws samples, and writes
the ProMP JSON that every `proguide` command reads (e.g. `proguide sample`).
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

import proguide

REPO = Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shape", default="Angle", help="a file of data/lasa/ (default Angle)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: a temporary one)")
    ap.add_argument("--fast", action="store_true", help="(no effect: this example is fast)")
    a = ap.parse_args()
    out = a.out or Path(tempfile.mkdtemp(prefix="proguide-fit-"))
    out.mkdir(parents=True, exist_ok=True)

    demos = proguide.read_demos(REPO / "data" / "lasa" / f"{a.shape}.csv")
    print(f"{a.shape}: {len(demos.trajectories)} demonstrations of shape {demos.trajectories[0].shape}")
    promp = proguide.ProMP.fit(demos.trajectories, n_basis=10, steps=100, dof_names=demos.dof_names)
    print(promp)

    mean, sd = promp.mean_trajectory(), promp.std_trajectory()
    print(f"mean starts at {np.round(mean[0], 2)} and ends at {np.round(mean[-1], 2)}")
    print(f"standard deviation: largest {sd.max():.2f} at step {int(sd.max(axis=1).argmax())}, "
          f"at the end {np.round(sd[-1], 3)}")

    # The mean reproduces the demonstrations' average (resampled to 100 steps).
    resampled = np.stack([d[np.linspace(0, len(d) - 1, 100).round().astype(int)] for d in demos.trajectories])
    err = np.abs(mean - resampled.mean(axis=0)).max()
    print(f"largest gap between the mean and the demonstrations' average: {err:.3f}")

    samples = promp.sample_trajectories(50, seed=1)
    print(f"50 samples: end points spread {np.round(samples[:, -1].std(axis=0), 3)} (std per DoF)")

    path = out / f"{a.shape.lower()}.json"
    promp.save(path)
    again = proguide.ProMP.load(path)
    assert np.array_equal(again.weight_mean, promp.weight_mean)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
