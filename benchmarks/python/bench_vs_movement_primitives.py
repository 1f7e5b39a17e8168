"""proguide's Python package against movement_primitives 0.9.1 on the same work,
and a PRO run with a Python objective against the same objective built in.

    pip install ./python movement-primitives==0.9.1 numpy threadpoolctl
    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \\
        python benchmarks/python/bench_vs_movement_primitives.py [--repeats 7] [--json out.json]

(Build the package in release, the default of `pip install ./python`. Where
OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE are set, unset both for the run: they
hold a current NumPy to an older, slower kernel; the script prints the kernel
NumPy runs.)

The work, identical on both sides (checked before timing):

1. fit: the 7 LASA "Angle" demonstrations (1000 samples each, 2-D) by the
   same ridge regression: movement_primitives' ``weights(T, Y, lmbda)`` per
   demonstration, then the mean and the maximum-likelihood covariance
   (``np.cov(bias=True)``); ``proguide.ProMP.fit`` with ``steps=1000`` (no
   resampling), movement_primitives' basis width and the same lambda.
2. condition: 1 000 conditionings of that ProMP (100 steps), each on its own
   via point and phase, from the same distribution.
3. sample: 10 000 trajectories of 100 steps.
4. PRO: the same three objectives (start, a via point, end) built in, and
   written in Python (one NumPy call per batch), for the same seed and a
   fixed number of iterations.

Each figure is the median over ``--repeats`` runs of the whole piece of work.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import proguide
from proguide import objectives as O

import movement_primitives
from movement_primitives.promp import ProMP as MPProMP

REPO = Path(__file__).resolve().parents[2]


def median_time(fn, repeats: int) -> float:
    fn()  # warm up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "load": os.getloadavg()[0],
        "python": platform.python_version(),
        "numpy": np.__version__,
        "movement_primitives": movement_primitives.__version__,
        "proguide": proguide.__version__,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
    }
    try:
        from threadpoolctl import threadpool_info

        info["blas"] = [
            {k: p.get(k) for k in ("internal_api", "version", "architecture", "num_threads")}
            for p in threadpool_info()
        ]
    except ImportError:
        info["blas"] = "threadpoolctl not installed"
    return info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    a = ap.parse_args()
    r = a.repeats
    info = machine()
    print(json.dumps(info, indent=1))

    demos = proguide.read_demos(REPO / "data" / "lasa" / "Angle.csv").trajectories
    n, lam = 10, 1e-6
    width = proguide.movement_primitives_width(n)
    T1000 = np.linspace(0.0, 1.0, 1000)
    results = {}

    # 1. Fit.
    def fit_theirs():
        mp = MPProMP(n_dims=2, n_weights_per_dim=n)
        ws = np.array([mp.weights(T1000.copy(), y, lmbda=lam) for y in demos])
        return ws.mean(axis=0), np.cov(ws.T, bias=True)

    def fit_ours():
        return proguide.ProMP.fit(demos, n_basis=n, steps=1000, width=width, ridge=lam)

    m, c = fit_theirs()
    p = fit_ours()
    assert np.allclose(p.weight_mean, m, rtol=1e-9, atol=1e-9 * np.abs(m).max())
    assert np.allclose(p.weight_cov, c, rtol=1e-9, atol=1e-9 * np.abs(c).max())
    results["fit 7 LASA demonstrations (1000 samples)"] = (median_time(fit_theirs, r), median_time(fit_ours, r))

    # 2. Conditionings, on a 100-step ProMP with the same distribution.
    ours = proguide.ProMP.from_weight_distribution(p.weight_mean, p.weight_cov, n_basis=n, steps=100, width=width)
    theirs = MPProMP(n_dims=2, n_weights_per_dim=n).from_weight_distribution(p.weight_mean.copy(), p.weight_cov.copy())
    rng = np.random.default_rng(0)
    ts = rng.uniform(0.0, 1.0, 1000)
    mean100 = ours.mean_trajectory()
    ys = mean100[np.round(ts * 99).astype(int)] + rng.normal(0.0, 1.0, (1000, 2))
    y_cov = 1e-2 * np.eye(2)

    def cond_theirs():
        return [theirs.condition_position(y, y_cov=y_cov, t=t) for y, t in zip(ys, ts)]

    def cond_ours():
        return [ours.condition_position(y, t, y_cov=y_cov) for y, t in zip(ys, ts)]

    a_, b_ = cond_ours()[-1], cond_theirs()[-1]
    assert np.allclose(a_.weight_mean, b_.weight_mean, rtol=1e-10, atol=1e-10 * np.abs(b_.weight_mean).max())
    results["1 000 conditionings"] = (median_time(cond_theirs, r), median_time(cond_ours, r))

    # 3. Samples.
    T100 = np.linspace(0.0, 1.0, 100)

    def sample_theirs():
        return theirs.sample_trajectories(T100.copy(), 10000, np.random.RandomState(0))

    def sample_ours():
        return ours.sample_trajectories(10000, seed=0)

    s1, s2 = sample_theirs(), sample_ours()
    assert s1.shape == s2.shape == (10000, 100, 2)
    # Different generators: compare the moments, not the draws.
    assert np.allclose(s1.mean(axis=0), s2.mean(axis=0), atol=0.1 * np.sqrt(ours.var_trajectory().max()))
    results["10 000 samples (100 steps)"] = (median_time(sample_theirs, r), median_time(sample_ours, r))

    # 4. PRO: built-in objectives against the same costs in Python.
    start, via, end = mean100[0], mean100[50] + [3.0, -2.0], mean100[-1] + [1.0, 1.0]

    def py_start(tr):
        return np.sqrt(((tr[:, 0, :] - start) ** 2).sum(axis=1))

    def py_via(tr):
        # The smallest squared distance over the steps, then one square root
        # per trajectory (np.hypot of the two coordinates, py_via_hypot, is
        # about 5 times slower in NumPy: it guards against overflow; a sum
        # over the last axis of length 2 is slower still).
        dx = tr[:, :, 0] - via[0]
        dy = tr[:, :, 1] - via[1]
        dx *= dx
        dy *= dy
        dx += dy
        return np.sqrt(dx.min(axis=1))

    def py_via_hypot(tr):
        return np.hypot(tr[:, :, 0] - via[0], tr[:, :, 1] - via[1]).min(axis=1)

    def py_end(tr):
        return np.sqrt(((tr[:, -1, :] - end) ** 2).sum(axis=1))

    kw = dict(beta=2.0, samples=100, iterations=100, seed=0, epsilon=1e-12)
    built = [O.Start(start), O.Via(via), O.End(end)]
    python = [py_start, py_via, py_end]
    rb = proguide.optimize(ours, built, **kw)
    rp = proguide.optimize(ours, python, **kw)
    assert rb.iterations == rp.iterations == 100
    assert np.allclose(rb.promp.weight_mean, rp.promp.weight_mean, rtol=1e-8, atol=1e-8)
    t_built = median_time(lambda: proguide.optimize(ours, built, **kw), r)
    t_py = median_time(lambda: proguide.optimize(ours, python, **kw), r)
    pro = {"PRO, 100 iterations, start + via + end": (t_built, t_py)}
    hypot = [py_start, py_via_hypot, py_end]
    rh = proguide.optimize(ours, hypot, **kw)
    assert np.allclose(rb.promp.weight_mean, rh.promp.weight_mean, rtol=1e-8, atol=1e-8)
    pro["PRO, 100 iterations, start + via (np.hypot) + end"] = (
        t_built,
        median_time(lambda: proguide.optimize(ours, hypot, **kw), r),
    )
    # One cheap objective: the binding's own cost per call dominates.
    pro["PRO, 100 iterations, end only"] = (
        median_time(lambda: proguide.optimize(ours, [O.End(end)], **kw), r),
        median_time(lambda: proguide.optimize(ours, [py_end], **kw), r),
    )
    # The binding's cost alone: a Python objective that costs nothing
    # (zeros: the relevance is skipped; 2 calls per iteration, the mean
    # riding along as an extra row, and 1 for the last mean).
    calls = [0]

    def nothing(tr):
        calls[0] += 1
        return np.zeros(len(tr))

    t_nothing = median_time(lambda: proguide.optimize(ours, [nothing], **kw), r)
    per_call = t_nothing / (calls[0] / (r + 1))
    # The objectives' own NumPy time, on a batch as the optimizer hands it
    # over (a sampled batch of 100 trajectories, in the binding's layout).
    grabbed = []

    def grab(tr):
        grabbed.append(tr)
        return np.zeros(len(tr))

    proguide.optimize(ours, [grab], **dict(kw, iterations=1))
    tr100 = next(t for t in grabbed if len(t) == 100)
    user = {
        f.__name__: median_time(lambda f=f: [f(tr100) for _ in range(100)], r) / 100
        for f in python + [py_via_hypot]
    }

    print()
    print(f"{'work':<45} {'movement_primitives':>20} {'proguide':>12} {'speed-up':>9}")
    out = {"machine": info, "repeats": r, "results": {}}
    for k, (theirs_t, ours_t) in results.items():
        print(f"{k:<45} {theirs_t * 1e3:>17.2f} ms {ours_t * 1e3:>9.2f} ms {theirs_t / ours_t:>8.1f}x")
        out["results"][k] = {"movement_primitives_s": theirs_t, "proguide_s": ours_t, "speedup": theirs_t / ours_t}
    print()
    print(f"{'work':<45} {'built in':>12} {'Python':>12} {'ratio':>9}")
    for k, (tb, tp) in pro.items():
        print(f"{k:<45} {tb * 1e3:>9.1f} ms {tp * 1e3:>9.1f} ms {tp / tb:>8.2f}x")
        out["results"][k] = {"built_in_s": tb, "python_s": tp, "ratio": tp / tb}
    print(f"a Python objective that does nothing: {t_nothing * 1e3:.2f} ms per run, "
          f"{per_call * 1e6:.1f} us per call (binding + optimizer)")
    print("the objectives' own NumPy time per call on a batch of 100 trajectories as handed over: "
          + ", ".join(f"{k} {v * 1e6:.1f} us" for k, v in user.items()))
    out["results"]["python objective that does nothing"] = {"run_s": t_nothing, "per_call_s": per_call}
    out["results"]["numpy time per call, 100 trajectories"] = user
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
