"""Run the self-improvement loop's PRO jobs on a Ray cluster.

    pip install ray
    python examples/python/ray_train.py [--address auto] [--batch 8] [--iterations 1000] [--fast]

`proguide.train(..., executor=ex)` hands each batch of B environments to any
`concurrent.futures` executor: the jobs are JSON strings, and each worker
calls `proguide.run_job` (it rebuilds the task from a small spec once per
process). `RayExecutor` below is such an executor over Ray remote calls, so
the same loop runs on one machine or on a cluster (docs/scale.md). The
result depends on the batch size and the seed only: the example checks it
against the same loop run in this process.

Without `--address`, a local Ray cluster with two worker CPUs is started;
with `--address auto` (or `ray://HEAD:10001`) the script joins a running
cluster (`ray start --head` on the head node, `ray start --address
HEAD:6379` on the others; every node needs this Python environment with
proguide installed).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import time
from typing import Any, Callable

import ray

import proguide


def _call(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    return fn(*args, **kwargs)


class RayExecutor(concurrent.futures.Executor):
    """A `concurrent.futures.Executor` whose calls run as Ray tasks (one CPU
    each by default; pass e.g. `num_cpus=2` to reserve more)."""

    def __init__(self, **options: Any) -> None:
        remote = ray.remote(_call)
        self._remote = remote.options(**options) if options else remote

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
        # ObjectRef.future(): a concurrent.futures.Future of the result.
        return self._remote.remote(fn, *args, **kwargs).future()


def untimed(summary: dict) -> dict:
    """A run's summary without its wall-clock fields."""
    return {k: v for k, v in summary.items() if k not in ("seconds", "timing")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--address", default=None, help="a running cluster (auto, ray://HOST:PORT); default: start a local one")
    ap.add_argument("--cpus", type=int, default=2, help="CPUs of the local cluster (without --address)")
    ap.add_argument("--iterations", type=int, default=1000)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fast", action="store_true", help="a short loop (for CI)")
    ap.add_argument("--no-check", action="store_true", help="skip the comparison with a local run")
    a = ap.parse_args()
    iterations = 16 if a.fast else a.iterations
    batch = 4 if a.fast else a.batch
    held_out = 20 if a.fast else 200

    if a.address is None:
        ray.init(num_cpus=a.cpus, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=a.address, log_to_driver=False)
    try:
        t0 = time.perf_counter()
        on_ray = proguide.train(
            "particle", iterations=iterations, seed=a.seed, batch=batch, held_out=held_out,
            executor=RayExecutor(),
        )
        t_ray = time.perf_counter() - t0
        s = on_ray.summary
        print(f"on Ray ({ray.cluster_resources().get('CPU', 0):.0f} CPUs): {iterations} environments "
              f"in batches of {batch}, {s['solved']} solved, held-out success "
              f"{s['gpr_pro']['success_rate']:.3f} ({t_ray:.1f} s)")
    finally:
        ray.shutdown()

    if not a.no_check:
        t0 = time.perf_counter()
        local = proguide.train("particle", iterations=iterations, seed=a.seed, batch=batch, held_out=held_out)
        t_local = time.perf_counter() - t0
        same = local.to_json() == on_ray.to_json() and json.dumps(untimed(local.summary)) == json.dumps(
            untimed(on_ray.summary)
        )
        print(f"equal to the local run: {same} (local {t_local:.1f} s)")
        if not same:
            raise SystemExit("the Ray run differs from the local run")


if __name__ == "__main__":
    main()
