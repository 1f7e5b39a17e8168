"""train and Mapping: environments -> trajectory distributions (GP
regression of the ProMP weights with the self-improvement loop, paper §4),
one GP per mode (each way past each obstacle of the task); the batched loop
on any ``concurrent.futures`` executor (:class:`Trainer`, :func:`run_job`)."""

from __future__ import annotations

import json
import os
from typing import TYPE_CHECKING, Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._promp import PathLike, ProMP
from ._util import array, count, jsonable, path

if TYPE_CHECKING:  # (_guide imports this module's Mapping at run time)
    from ._guide import MappedGuide

DemosLike = Union[None, PathLike, Dict[str, Any], Sequence[Tuple[Sequence[float], Sequence[Any]]]]


class Alternative(NamedTuple):
    """One mode's inference at an environment (:meth:`Mapping.alternatives`)."""

    name: str
    """The mode's name: ``"single"`` for one GP, else ``obstacle:left`` /
    ``obstacle:right`` per obstacle, e.g. ``"cylinder:left"``."""
    mode: int
    """The mode as a bit set: bit ``i`` set when it passes obstacle ``i`` on
    its left."""
    solved: bool
    """Whether its mean trajectory passes the task's success test (False,
    unscored, for a mapping of one mode)."""
    cost: float
    """The sum of the task's objectives averaged over its mean and a few
    paired samples (lower is better; NaN for a mapping of one mode)."""
    promp: ProMP
    """The mode's ProMP (mean and diagonal variance, Eqs. 6-7)."""


class Mapping:
    """A trained mapping from an environment vector to a ProMP: one GP per
    weight and per mode of the task (each way past each of its obstacles;
    one mode for a task without obstacles or ``modes=1``). The content of a
    ``proguide.mapping.v1`` (one GP) or ``.v2`` (modes) model file."""

    __slots__ = ("_m",)

    def __init__(self, native: "_native.Mapping") -> None:
        if not isinstance(native, _native.Mapping):
            raise TypeError("Mapping() is built by proguide.train or Mapping.load")
        self._m = native

    @classmethod
    def load(cls, file: PathLike) -> "Mapping":
        """Read a model file (``model.json`` of ``proguide train`` or
        ``proguide reproduce``; ``proguide.mapping.v1`` or ``.v2``)."""
        return cls(_native.Mapping.load(path(file, "file")))

    def save(self, file: PathLike) -> None:
        """Write the model file (atomically), readable by ``proguide query``,
        ``plan``, ``guide`` and :meth:`load`."""
        self._m.save(path(file, "file"))

    def to_json(self) -> str:
        """The model JSON text."""
        return self._m.to_json()

    def query(self, env: Sequence[float]) -> ProMP:
        """The ProMP the mapping infers for ``env`` (mean and diagonal
        variance), as ``proguide query`` writes it: with several modes, the
        best one's (:meth:`alternatives`)."""
        e = array(env, "env", 1)
        return ProMP(self._m.query(e.tolist()))

    def alternatives(self, env: Sequence[float]) -> List[Alternative]:
        """Every mode's inference at ``env``, best first: ranked by the task's
        success test on the mode's mean trajectory, then by the objectives'
        cost (the model's recorded task scores them; a mapping of one mode
        gives that mode, unscored)."""
        e = array(env, "env", 1)
        return [
            Alternative(a["name"], a["mode"], a["solved"], a["cost"], ProMP(a["promp"]))
            for a in self._m.alternatives(e.tolist())
        ]

    def guide(
        self, env: Sequence[float], select: Optional[Dict[str, Any]] = None, **gains: Any
    ) -> "MappedGuide":
        """The virtual guide at ``env`` that follows the operator's mode
        (:class:`MappedGuide`, with its mode choice ``select``;
        ``proguide guide serve --model`` serves the same), with the force
        law's ``gains`` as for :class:`Guide`."""
        from ._guide import MappedGuide

        return MappedGuide(self, env, select, **gains)

    @property
    def modes(self) -> List[str]:
        """The names of the modes that have data, in mode order
        (``["single"]`` for one GP)."""
        return list(self._m.modes)

    @property
    def obstacles(self) -> List[str]:
        """The obstacles the modes refer to (empty for one GP)."""
        return list(self._m.obstacles)

    @property
    def baseline(self) -> Optional["Mapping"]:
        """After :func:`train`: the GPR-only mapping (the GP on the initial
        demonstrations, without self-improvement); None for a loaded model."""
        b = self._m.baseline
        return None if b is None else Mapping(b)

    @property
    def summary(self) -> Optional[Dict[str, Any]]:
        """After :func:`train`: the run's ``summary.json`` (held-out success,
        solved counts, timings); None for a loaded model."""
        return self._m.summary

    @property
    def env_dim(self) -> int:
        """Length of the environment vector."""
        return self._m.env_dim

    @property
    def task(self) -> Optional[str]:
        """The task the model was trained for (``particle``, ``arm``, a task
        file's name), if recorded."""
        return self._m.task

    @property
    def env_names(self) -> Optional[List[str]]:
        """Names of the environment's entries, if recorded."""
        return self._m.env_names

    @property
    def env_ranges(self) -> Optional[List[Tuple[float, float]]]:
        """Ranges of the environment's entries, if recorded."""
        r = self._m.env_ranges
        return None if r is None else [tuple(x) for x in r]  # type: ignore[misc]

    @property
    def n_dims(self) -> int:
        """DoFs of the inferred ProMPs."""
        return self._m.n_dims

    @property
    def n_basis(self) -> int:
        """Basis functions per DoF of the inferred ProMPs."""
        return self._m.n_basis

    @property
    def steps(self) -> int:
        """Time steps of the inferred ProMPs."""
        return self._m.steps

    def __len__(self) -> int:
        return len(self._m)

    def __repr__(self) -> str:
        return (
            f"Mapping(task={self.task!r}, env_dim={self.env_dim}, environments={len(self)}, "
            f"modes={self.modes!r})"
        )


def _demos(demos: DemosLike) -> Tuple[Optional[str], Optional[str]]:
    """A dataset as a file path or as the JSON dataset text."""
    if demos is None:
        return None, None
    if isinstance(demos, (str, os.PathLike)):
        return path(demos, "demos"), None
    if isinstance(demos, dict):
        return None, json.dumps(jsonable(demos))
    envs = []
    for i, item in enumerate(demos):
        try:
            env, ds = item
        except (TypeError, ValueError):
            raise TypeError(
                f"demos[{i}]: expected an (env, [demonstrations]) pair"
            ) from None
        e = array(env, f"demos[{i}] env", 1)
        trajs = []
        for j, d in enumerate(ds):
            a = array(d, f"demos[{i}] demonstration {j}")
            if a.ndim != 2:
                raise ValueError(
                    f"demos[{i}] demonstration {j}: expected an (n, D) array, got shape {tuple(a.shape)}"
                )
            trajs.append(a.tolist())
        envs.append({"env": e.tolist(), "demos": trajs})
    return None, json.dumps({"environments": envs})


def run_job(task_spec: str, job: str, optim: Optional[str] = None) -> str:
    """Run one job of the batched loop (its PRO runs) and return its outcome:
    what a worker of an executor calls, in any process that can import
    proguide. ``task_spec`` is :attr:`Trainer.task_spec` (the worker rebuilds
    the task from it once), ``job`` one of :meth:`Trainer.take_jobs`,
    ``optim`` :attr:`Trainer.optim` (None: the task's own PRO settings). All
    three are strings (JSON), so they pickle and travel anywhere; the
    outcome depends only on them."""
    return _native.run_job(task_spec, job, optim)


def _modes(modes: Any) -> str:
    if isinstance(modes, str) and modes == "all":
        return "task"
    if not isinstance(modes, bool) and isinstance(modes, int) and modes == 1:
        return "single"
    raise ValueError(
        f'modes: expected "all" (one GP per way past each obstacle) or 1 (the paper\'s single GP), got {modes!r}'
    )


def _task_kind(task: Union[str, PathLike]) -> str:
    if isinstance(task, str) and task in ("particle", "arm"):
        return task
    if isinstance(task, os.PathLike) or (isinstance(task, str) and task.endswith(".toml")):
        return "file"
    raise ValueError(
        f'task: unknown task {task!r}; use "particle", "arm" or the path of a task .toml file'
    )


class Trainer:
    """The self-improvement loop step by step, for running its PRO jobs
    elsewhere (what :func:`train` does with ``executor=``)::

        tr = Trainer("particle", iterations=1000, seed=0)
        while tr.remaining:
            jobs = tr.take_jobs(8)                      # JSON strings
            outs = [run_job(tr.task_spec, j, tr.optim) for j in jobs]  # anywhere
            tr.commit(outs)                             # any order
        mapping = tr.finish()

    The jobs of one :meth:`take_jobs` are inferred from the same state of
    the mapping; :meth:`commit` adds the solved ones in environment order.
    So the result depends on the batch sizes and the seed only, not on who
    runs the jobs or in which order they come back. Built-in ``particle``
    and task files (the arm's refinement loop runs in-process only).
    Arguments as :func:`train`."""

    __slots__ = ("_t",)

    def __init__(
        self,
        task: Union[str, PathLike] = "particle",
        demos: DemosLike = None,
        iterations: Optional[int] = None,
        seed: int = 0,
        *,
        modes: Any = "all",
        **options: Any,
    ) -> None:
        kind = _task_kind(task)
        dpath, djson = _demos(demos)
        options = dict(options, modes=_modes(modes))
        opts = json.dumps(jsonable(options))
        s = count(seed, "seed")
        its = 1000 if iterations is None else count(iterations, "iterations", 1)
        if kind == "particle":
            self._t = _native.Trainer.particle(its, s, dpath, djson, opts)
        elif kind == "file":
            self._t = _native.Trainer.declared(path(task, "task"), its, s, dpath, djson, opts)
        else:
            raise ValueError(
                "task: the arm's refinement loop runs in-process only (train(\"arm\", batch=B) "
                "runs a batch's PRO runs in parallel); a Trainer or an executor takes "
                "\"particle\" or a task file"
            )

    @property
    def task_spec(self) -> str:
        """What a worker rebuilds the task from (JSON: the particle task's
        settings, or a task file's text)."""
        return self._t.task_spec

    @property
    def optim(self) -> str:
        """The PRO settings of the jobs (JSON)."""
        return self._t.optim

    @property
    def remaining(self) -> int:
        """Environments not yet handed out."""
        return self._t.remaining

    @property
    def iterations(self) -> int:
        """Environments of the loop."""
        return self._t.iterations

    def take_jobs(self, n: int) -> List[str]:
        """The next ``n`` environments' jobs (fewer at the end), JSON strings
        for :func:`run_job`. Commit their outcomes before taking more."""
        return self._t.take_jobs(count(n, "n", 1))

    def advance(self) -> None:
        """Compute part of the next batch's inferences now, while the jobs
        handed out run elsewhere (``proguide train`` does this beside each
        batch). Only when that work is done changes, never a result; call
        it between :meth:`take_jobs` and :meth:`commit`, or not at all."""
        self._t.advance()

    def run_jobs(self, jobs: Sequence[str]) -> List[str]:
        """Run jobs here, in parallel over this machine's cores (equal to
        :func:`run_job` on each)."""
        return self._t.run_jobs(list(jobs))

    def commit(self, outcomes: Sequence[str]) -> None:
        """Add the outcomes of the jobs handed out (in any order)."""
        self._t.commit(list(outcomes))

    def finish(self) -> "Mapping":
        """Evaluate on the held-out set: the trained :class:`Mapping` (with
        its :attr:`~Mapping.baseline` and :attr:`~Mapping.summary`)."""
        return Mapping(self._t.finish())


def train(
    task: Union[str, PathLike] = "particle",
    demos: DemosLike = None,
    iterations: Optional[int] = None,
    seed: int = 0,
    *,
    modes: Any = "all",
    batch: int = 1,
    executor: Any = None,
    **options: Any,
) -> Mapping:
    """Train a mapping environment -> ProMP with the self-improvement loop,
    the same run as ``proguide train`` (and the same model file).

    ``task``: ``"particle"`` (paper §5.2), ``"arm"`` (§5.3, the 7-DoF arm
    around a cylinder) or the path of a task TOML file (``--task-file``).
    ``demos``: None (the built-in tasks' simulated demonstrator), the path of
    an environment-tagged JSON dataset, the same dataset as a dict, or a list
    of ``(env, [demonstrations (n, D)])`` pairs. ``iterations``: loop
    iterations (particle and task files: 1000; arm: inferences, default one
    per stored environment).

    ``modes``: ``"all"`` (default; one GP per way past each obstacle of the
    task: the arm's cylinder, a task file's ``clearance`` objectives) or
    ``1`` (the paper's single GP). ``batch``: environments per batch
    (``--batch``; 1, the default, is the paper's loop): ``B`` environments
    are inferred from one state of the mapping, their PRO runs go in
    parallel, then the solved ones are added in order. ``executor``: a
    ``concurrent.futures.Executor`` (``ProcessPoolExecutor``,
    ``ThreadPoolExecutor``, one backed by a cluster) that runs each batch's
    jobs (:func:`run_job`); None runs them in this process. The result
    depends on ``batch`` and ``seed`` only, not on the executor.

    ``options``: fields of the task's settings (particle: ``start``
    ("fixed" | "free"), ``objective`` ("walls" | "hole_center"), ``basis``,
    ``width``, ``ridge``, ``steps``, ``phase``, ``beta``, ``samples``,
    ``max_iterations``, ...; arm: ``basis``, ``steps``, ``beta``, ...,
    ``held_out``, ``switch_trials``, ``duration``; every task: ``alpha``, a number or
    ``"auto"``, and ``cov``, ``"diag"`` or ``"full"``, as ``--alpha`` and ``--cov``), of the loop
    (``held_out``, ``held_out_seed``, ``stored_variance``, ``mode_margin``,
    ``mode_start``) and ``init_var`` (a variance floor that admits
    single-demonstration environments). Unknown options are a ``TypeError``
    listing the known ones.
    """
    kind = _task_kind(task)
    b = count(batch, "batch", 1)
    if executor is not None:
        if not callable(getattr(executor, "map", None)):
            raise TypeError(
                f"executor: expected a concurrent.futures.Executor (with map), got {type(executor).__name__}"
            )
        tr = Trainer(task, demos, iterations, seed, modes=modes, batch=b, **options)
        spec, optim = tr.task_spec, tr.optim
        while tr.remaining:
            jobs = tr.take_jobs(b)
            n = len(jobs)
            # Executor.map submits every job at once; while they run, this
            # process works ahead on the next batch's inferences.
            running = executor.map(run_job, [spec] * n, jobs, [optim] * n)
            tr.advance()
            tr.commit(list(running))
        return tr.finish()
    dpath, djson = _demos(demos)
    options = dict(options, modes=_modes(modes), batch=b)
    opts = json.dumps(jsonable(options))
    s = count(seed, "seed")
    its = None if iterations is None else count(iterations, "iterations", 1)
    if kind == "particle":
        m = _native.train_particle(1000 if its is None else its, s, dpath, djson, opts)
    elif kind == "arm":
        m = _native.train_arm(its, s, dpath, djson, opts)
    else:
        m = _native.train_declared(
            path(task, "task"), 1000 if its is None else its, s, dpath, djson, opts
        )
    return Mapping(m)
