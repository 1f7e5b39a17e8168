"""optimize: PRO (Ewerton et al. 2019, Algorithm 2), RWR and RWPO."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._promp import ProMP
from ._util import count, jsonable, number
from .objectives import Custom, Objective, ObjectiveLike

ObjectiveError = _native.ObjectiveError


@dataclass(frozen=True)
class OptimizeResult:
    """What :func:`optimize` returns."""

    promp: ProMP
    """The optimized distribution: a diagonal covariance, or a full one for
    PRO and RWR with ``full_covariance=True``."""
    iterations: int
    """Iterations run."""
    converged: bool
    """True when the sampled objective values settled before the limit."""
    trace: np.ndarray
    """``(iterations, K)``: per iteration, each objective's mean over its
    sampled trajectories (its value on the mean when it was skipped)."""
    trace_mean: np.ndarray
    """``(iterations, K)``: each objective on the mean trajectory after the
    iteration."""
    names: Tuple[str, ...]
    """The objectives' names, in order (the columns of the traces)."""
    skipped: List[List[str]]
    """Per iteration, the objectives skipped (no relevant weight)."""
    relevance_seconds: Optional[float]
    """RWPO only: seconds spent learning the relevance."""

    def __repr__(self) -> str:
        # The traces and the skipped lists have one row per iteration: the
        # summary shows the last row of the mean's trace instead.
        last = ", ".join(
            f"{n}={v:.6g}" for n, v in zip(self.names, self.trace_mean[-1])
        ) if len(self.trace_mean) else ""
        return (
            f"OptimizeResult(iterations={self.iterations}, converged={self.converged}, "
            f"final_on_mean={{{last}}}, promp={self.promp!r})"
        )


def _callable_name(fn: Any, k: int) -> str:
    name = getattr(fn, "__name__", None)
    if not isinstance(name, str) or not name.isidentifier():
        return f"callable_{k}"
    return name


def _prepare(objectives: Any) -> List[Union[str, Tuple[str, Any]]]:
    if isinstance(objectives, (Objective, dict, Custom)) or callable(objectives):
        objectives = [objectives]
    out: List[Union[str, Tuple[str, Any]]] = []
    for k, o in enumerate(objectives):
        if isinstance(o, Objective):
            out.append(json.dumps(o.to_spec()))
        elif isinstance(o, dict):
            out.append(json.dumps(jsonable(o)))
        elif isinstance(o, Custom):
            out.append((o.name or _callable_name(o.fn, k), o.fn))
        elif callable(o):
            out.append((_callable_name(o, k), o))
        else:
            raise TypeError(
                f"objectives[{k}]: expected an objective (proguide.objectives.*, a dict with "
                f"'kind', or a callable), got {type(o).__name__}"
            )
    return out


def optimize(
    promp: ProMP,
    objectives: Union[ObjectiveLike, Sequence[ObjectiveLike]],
    algo: str = "pro",
    beta: float = 10.0,
    samples: int = 100,
    iterations: int = 200,
    seed: int = 0,
    **settings: Any,
) -> OptimizeResult:
    """Improve ``promp`` for ``objectives`` (in order, one update per
    objective per iteration) with PRO (``algo="pro"``: relevance from the
    Pearson correlation, recomputed every iteration), RWR or RWPO; the
    rewards are ``exp(-beta o)``, ``samples`` trajectories per objective per
    iteration, at most ``iterations`` iterations. The random draws come from
    ``seed`` (the draws of ``proguide optimize --seed``).

    ``settings``: ``relevance_samples`` (100), ``sigma_rel2`` (1e-5),
    ``z_rel`` (0), ``epsilon`` (1e-3), ``window`` (5), ``var_floor`` (1e-10),
    ``full_covariance`` (False; PRO and RWR: start from the ProMP's full
    covariance and learn a full one, the relevance of directions in weight
    space for PRO, ``proguide optimize --cov full``), ``init_var`` (start
    from ``N(mean, init_var I)`` instead of the ProMP's covariance).

    A Python objective gets each batch of trajectories ``(S, steps, D)`` in
    one call (with the GIL held only for that call) and returns ``S`` costs,
    one per trajectory from its own row (the first batch of an iteration
    carries the previous iteration's mean trajectory as an extra last row:
    its cost is the trace's value on the mean; the batch is a view whose
    DoFs are each a contiguous ``(S, steps)`` block, not C order);
    if it raises, :class:`ObjectiveError` names it (the original exception
    is the ``__cause__``); a wrong shape or a non-finite cost is a
    ``ValueError`` naming it.
    """
    if not isinstance(promp, ProMP):
        raise TypeError(f"promp: expected a proguide.ProMP, got {type(promp).__name__}")
    prepared = _prepare(objectives)
    d: Dict[str, Any] = _native.optimize(
        promp._p,
        prepared,
        str(algo),
        number(beta, "beta"),
        count(samples, "samples"),
        count(iterations, "iterations"),
        count(seed, "seed"),
        **settings,
    )
    return OptimizeResult(
        promp=ProMP(d["promp"]),
        iterations=int(d["iterations"]),
        converged=d["stopped"] == "converged",
        trace=d["trace"],
        trace_mean=d["trace_mean"],
        names=tuple(d["names"]),
        skipped=[list(s) for s in d["skipped"]],
        relevance_seconds=d["relevance_seconds"],
    )
