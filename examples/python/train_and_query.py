"""Train the particle task's mapping (environment -> ProMP) and query it.

    python examples/python/train_and_query.py [--fast] [--out DIR]

The paper's §5.2 task: a point particle goes from (0.5, 5) through the hole
of a wall at (x_c, y_c) to a goal (x_g, y_g). `proguide.train` runs the
self-improvement loop (GP inference, PRO, solved environments added to the
data) exactly as `proguide train --task particle`, and writes the same
model file. The trained mapping then gives a trajectory distribution for a
new environment without any optimization.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

import proguide


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="a short loop (for CI)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: a temporary one)")
    a = ap.parse_args()
    out = a.out or Path(tempfile.mkdtemp(prefix="proguide-train-"))
    out.mkdir(parents=True, exist_ok=True)

    iterations = 40 if a.fast else 1000
    mapping = proguide.train("particle", iterations=iterations, seed=0, held_out=50 if a.fast else 200)
    s = mapping.summary
    print(f"{iterations} self-improvement iterations: {s['solved']} solved, {s['unsolved']} unsolved")
    print(f"held-out success without optimization: GPR+PRO {s['gpr_pro']['success_rate']:.3f}, "
          f"GPR on the demonstrations only {s['gpr_only']['success_rate']:.3f}")

    env = [5.0, 6.0, 8.5, 3.0]  # hole at (5, 6), goal (8.5, 3)
    promp = mapping.query(env)
    m = promp.mean_trajectory()
    i = int(np.abs(m[:, 0] - env[0]).argmin())
    print(f"query {env}: starts at {np.round(m[0], 2)}, crosses x = {env[0]} at y = {m[i, 1]:.2f} "
          f"(hole {env[1] - 1:.0f}..{env[1] + 1:.0f}), ends at {np.round(m[-1], 2)}")

    path = out / "model.json"
    mapping.save(path)
    # The loaded model factors the GP afresh; the trained one was grown by
    # incremental updates: the same to rounding.
    again = proguide.Mapping.load(path)
    assert np.allclose(again.query(env).weight_mean, promp.weight_mean, rtol=1e-7, atol=1e-9)
    print(f"wrote {path} (proguide query {path} --env=5,6,8.5,3)")


if __name__ == "__main__":
    main()
