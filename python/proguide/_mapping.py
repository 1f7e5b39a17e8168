"""train and Mapping: environments -> trajectory distributions (GP
regression of the ProMP weights with the self-improvement loop, paper §4)."""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._promp import PathLike, ProMP
from ._util import array, count, jsonable, path

DemosLike = Union[None, PathLike, Dict[str, Any], Sequence[Tuple[Sequence[float], Sequence[Any]]]]


class Mapping:
    """A trained mapping from an environment vector to a ProMP (one GP per
    weight); the content of a ``proguide.mapping.v1`` model file."""

    __slots__ = ("_m",)

    def __init__(self, native: "_native.Mapping") -> None:
        if not isinstance(native, _native.Mapping):
            raise TypeError("Mapping() is built by proguide.train or Mapping.load")
        self._m = native

    @classmethod
    def load(cls, file: PathLike) -> "Mapping":
        """Read a model file (``proguide train``'s ``model.json``)."""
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
        variance), as ``proguide query`` writes it."""
        e = array(env, "env", 1)
        return ProMP(self._m.query([float(x) for x in e]))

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
        return f"Mapping(task={self.task!r}, env_dim={self.env_dim}, environments={len(self)})"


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


def train(
    task: Union[str, PathLike] = "particle",
    demos: DemosLike = None,
    iterations: Optional[int] = None,
    seed: int = 0,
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

    ``options``: fields of the task's settings (particle: ``start``
    ("fixed" | "free"), ``objective`` ("walls" | "hole_center"), ``basis``,
    ``width``, ``ridge``, ``steps``, ``phase``, ``beta``, ``samples``,
    ``max_iterations``, ...; arm: ``basis``, ``steps``, ``beta``, ...,
    ``held_out``, ``switch_trials``, ``duration``, ``alpha``), of the loop
    (``held_out``, ``held_out_seed``, ``stored_variance``) and ``init_var``
    (a variance floor that admits single-demonstration environments).
    Unknown options are a ``TypeError`` listing the known ones.
    """
    dpath, djson = _demos(demos)
    opts = json.dumps(jsonable(options))
    s = count(seed, "seed")
    its = None if iterations is None else count(iterations, "iterations", 1)
    if isinstance(task, str) and task == "particle":
        m = _native.train_particle(1000 if its is None else its, s, dpath, djson, opts)
    elif isinstance(task, str) and task == "arm":
        m = _native.train_arm(its, s, dpath, djson, opts)
    elif isinstance(task, os.PathLike) or (isinstance(task, str) and task.endswith(".toml")):
        m = _native.train_declared(
            path(task, "task"), 1000 if its is None else its, s, dpath, djson, opts
        )
    else:
        raise ValueError(
            f'task: unknown task {task!r}; use "particle", "arm" or the path of a task .toml file'
        )
    return Mapping(m)
