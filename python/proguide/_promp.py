"""ProMP: a distribution over trajectories (basis functions and a Gaussian
over their weights)."""

from __future__ import annotations

import math
import os
from typing import Any, List, NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _native
from ._util import array, count, number, path

ArrayLike = Any
PathLike = Union[str, "os.PathLike[str]"]


def movement_primitives_width(n_basis: int, overlap: float = 0.7) -> float:
    """The basis width movement_primitives (0.9.1) uses for ``n_basis``
    functions: its Gaussians have variance ``h = -1 / (8 N^2 ln(overlap))``,
    so the width (standard deviation) is ``sqrt(h)``. Pass it as ``width=``
    to use the same basis."""
    n = count(n_basis, "n_basis", 1)
    o = number(overlap, "overlap")
    if not 0.0 < o < 1.0:
        raise ValueError(f"overlap: must be in (0, 1), got {o}")
    return math.sqrt(-1.0 / (8.0 * n * n * math.log(o)))


class Demos(NamedTuple):
    """Demonstrations read from a file."""

    dof_names: List[str]
    """Names of the DoFs (the CSV header's columns after ``demo,t``)."""
    trajectories: List[np.ndarray]
    """One ``(n_i, D)`` array per demonstration."""
    times: List[Optional[np.ndarray]]
    """Time stamps per demonstration (None where the file has none)."""


def read_demos(file: PathLike) -> Demos:
    """Read demonstrations: a ``.csv`` (long format ``demo,t,<dofs>``), a
    ``.json`` environment-tagged dataset (all environments flattened) or a
    ``.npy`` array ``(n, T, D)``, as ``proguide fit --demos`` reads them."""
    names, trajs, times = _native.read_demos(path(file, "file"))
    return Demos(list(names), list(trajs), list(times))


# A ProMP wrapper without ``__init__``'s check, for natives made here.
_new = object.__new__


def _trajectories(trajectories: Any) -> List[np.ndarray]:
    if isinstance(trajectories, np.ndarray):
        if trajectories.ndim == 3:
            return [array(t, f"trajectories[{i}]") for i, t in enumerate(trajectories)]
        if trajectories.dtype != object:
            raise ValueError(
                "trajectories: expected a list of (n_i, D) arrays or an (n, T, D) array, "
                f"got an array of shape {tuple(trajectories.shape)}"
            )
    try:
        items = list(trajectories)
    except TypeError:
        raise TypeError(
            "trajectories: expected a list of (n_i, D) arrays or an (n, T, D) array"
        ) from None
    if not items:
        raise ValueError("trajectories: no demonstrations")
    out = []
    for i, t in enumerate(items):
        a = array(t, f"trajectories[{i}]")
        if a.ndim == 1:
            a = a.reshape(-1, 1)
        if a.ndim != 2:
            raise ValueError(
                f"trajectories[{i}]: expected a 2-D array (n_i, D), got shape {tuple(a.shape)}"
            )
        out.append(a)
    return out


class ProMP:
    """A Probabilistic Movement Primitive: ``N`` normalized Gaussian basis
    functions per DoF on the phase ``[0, 1]``, ``steps`` time steps and a
    Gaussian over the ``D N`` weights, DoF-major (all weights of DoF 0, then
    DoF 1, ...), as in movement_primitives.

    Build one with :meth:`fit`, :meth:`from_weight_distribution` or
    :meth:`load`; methods that change the distribution return a new ProMP.
    """

    __slots__ = ("_p",)

    def __init__(self, native: "_native.ProMP") -> None:
        if type(native) is not _native.ProMP:
            raise TypeError(
                "ProMP() is built by ProMP.fit, ProMP.from_weight_distribution or ProMP.load"
            )
        self._p = native

    # -- construction -----------------------------------------------------

    @classmethod
    def fit(
        cls,
        trajectories: Any,
        times: Optional[Sequence[ArrayLike]] = None,
        n_basis: int = 10,
        steps: int = 100,
        width: Optional[float] = None,
        ridge: float = 1e-6,
        phase: str = "index",
        dof_names: Optional[Sequence[str]] = None,
    ) -> "ProMP":
        """Fit to demonstrations, exactly as ``proguide fit`` does: each
        demonstration is resampled to ``steps`` points by linear interpolation
        over its phase (``phase="index"``: sample ``i`` of ``n`` at ``i/(n-1)``;
        ``"time"``: from ``times``), its weights are the ridge regression
        ``(Phi^T Phi + ridge I)^-1 Phi^T y`` per DoF, and the distribution is
        their mean and maximum-likelihood covariance (divisor = number of
        demonstrations).

        ``trajectories``: a list of ``(n_i, D)`` arrays (lengths may differ)
        or an ``(n, T, D)`` array. ``width`` defaults to ``0.7 / (n_basis - 1)``.
        """
        demos = _trajectories(trajectories)
        ts = None
        if times is not None:
            ts = [array(t, f"times[{i}]", 1) for i, t in enumerate(times)]
        native = _native.ProMP.fit(
            demos,
            ts,
            count(n_basis, "n_basis"),
            count(steps, "steps"),
            None if width is None else number(width, "width"),
            number(ridge, "ridge"),
            str(phase),
            None if dof_names is None else [str(n) for n in dof_names],
        )
        return cls(native)

    @classmethod
    def from_weight_distribution(
        cls,
        mean: ArrayLike,
        cov: ArrayLike,
        n_basis: int,
        steps: int = 100,
        width: Optional[float] = None,
        dof_names: Optional[Sequence[str]] = None,
    ) -> "ProMP":
        """A ProMP from a weight distribution: ``mean`` (``D N``, DoF-major) and
        ``cov``, a full ``(D N, D N)`` covariance or a vector of ``D N``
        variances (a diagonal one). ``D`` is ``len(mean) / n_basis``."""
        m = array(mean, "mean", 1)
        c = array(cov, "cov")
        if c.ndim == 2:
            full, var = c, None
        elif c.ndim == 1:
            full, var = None, c
        else:
            raise ValueError(
                f"cov: expected a (D N, D N) matrix or D N variances, got shape {tuple(c.shape)}"
            )
        native = _native.ProMP.from_weight_distribution(
            m,
            full,
            var,
            count(n_basis, "n_basis"),
            count(steps, "steps"),
            None if width is None else number(width, "width"),
            None if dof_names is None else [str(n) for n in dof_names],
        )
        return cls(native)

    @classmethod
    def load(cls, file: PathLike) -> "ProMP":
        """Read a ProMP JSON file (``proguide.promp.v1``, as ``proguide fit``
        writes it)."""
        return cls(_native.ProMP.load(path(file, "file")))

    @classmethod
    def from_json(cls, text: str) -> "ProMP":
        """Parse ProMP JSON text."""
        return cls(_native.ProMP.from_json(str(text)))

    def save(self, file: PathLike) -> None:
        """Write the ProMP JSON file (atomically), readable by every
        ``proguide`` command that takes a ProMP."""
        self._p.save(path(file, "file"))

    def to_json(self) -> str:
        """The ProMP JSON text ``save`` writes."""
        return self._p.to_json()

    # -- trajectories -------------------------------------------------------

    def mean_trajectory(self) -> np.ndarray:
        """Mean trajectory, ``(steps, D)``."""
        return self._p.mean_trajectory()

    def var_trajectory(self) -> np.ndarray:
        """Variance of each DoF at each step, ``(steps, D)``."""
        return self._p.var_trajectory()

    def std_trajectory(self) -> np.ndarray:
        """Standard deviation of each DoF at each step, ``(steps, D)``."""
        return np.sqrt(self._p.var_trajectory())

    def cov_trajectory(self, order: str = "dof") -> np.ndarray:
        """Covariance of the whole trajectory, ``(steps D, steps D)``.

        ``order="dof"`` (default) indexes rows and columns as ``d * steps + t``
        (all steps of DoF 0, then DoF 1: movement_primitives' order);
        ``order="time"`` as ``t * D + d`` (the Rust library's order)."""
        if order not in ("dof", "time"):
            raise ValueError(f'order: expected "dof" or "time", got {order!r}')
        return self._p.cov_trajectory(order == "dof")

    def trajectory(self, weights: ArrayLike) -> np.ndarray:
        """The trajectory ``(steps, D)`` of one weight vector (``D N``)."""
        return self._p.trajectory(array(weights, "weights", 1))

    def sample_trajectories(self, n: int, seed: int = 0) -> np.ndarray:
        """``n`` trajectories drawn from the distribution, ``(n, steps, D)``.
        The draws are those of ``proguide sample --n N --seed SEED``."""
        return self._p.sample_trajectories(count(n, "n", 1), count(seed, "seed"))

    def sample_weights(self, n: int, seed: int = 0) -> np.ndarray:
        """``n`` weight vectors ``(n, D N)``, the draws behind
        :meth:`sample_trajectories` with the same seed."""
        return self._p.sample_weights(count(n, "n", 1), count(seed, "seed"))

    def condition_position(
        self,
        y_mean: ArrayLike,
        t: float,
        y_cov: Optional[ArrayLike] = None,
        *,
        t_max: float = 1.0,
    ) -> "ProMP":
        """Condition on a via point: the trajectories pass through ``y_mean``
        (``D`` values) at phase ``t / t_max`` in ``[0, 1]`` with observation
        covariance ``y_cov`` (``(D, D)``; None: ``1e-6 I``). Returns a new ProMP
        (Paraschos et al. 2013: ``mu' = mu + L (y - Psi^T mu)``,
        ``Sigma' = Sigma - L Psi^T Sigma``, ``L = Sigma Psi (y_cov + Psi^T Sigma Psi)^-1``,
        solved by Cholesky)."""
        if t_max == 1.0:
            # The usual call (float64 arrays, a float phase) goes straight
            # through (this is called in loops); the native call refuses
            # anything else with a TypeError, and then the arguments are
            # converted and checked below.
            try:
                native = self._p.condition_position(y_mean, t, y_cov)
            except TypeError:
                pass
            else:
                out = _new(ProMP)
                out._p = native
                return out
        y = array(y_mean, "y_mean", 1)
        z = number(t, "t")
        if t_max != 1.0:
            tm = number(t_max, "t_max")
            if not (math.isfinite(tm) and tm > 0.0):
                raise ValueError(f"t_max: must be a positive number, got {tm}")
            z = z / tm
        c = y_cov
        if c is not None:
            if np.ndim(c) == 0:
                c = array(c, "y_cov").reshape(()) * np.eye(self.n_dims)
            c = array(c, "y_cov")
            if c.ndim != 2:
                raise ValueError(
                    f"y_cov: expected a ({self.n_dims}, {self.n_dims}) matrix, got shape {tuple(c.shape)}"
                )
        return ProMP(self._p.condition_position(y, z, c))

    def with_weights(
        self, mean: ArrayLike, cov: Optional[ArrayLike] = None
    ) -> "ProMP":
        """The same basis and steps with another weight distribution
        (``cov`` full ``(D N, D N)``, or ``D N`` variances; None keeps the
        current covariance)."""
        m = array(mean, "mean", 1)
        if cov is None:
            return ProMP(self._p.with_weights(m, cov=self._p.weight_cov))
        c = array(cov, "cov")
        if c.ndim == 1:
            return ProMP(self._p.with_weights(m, var=c))
        return ProMP(self._p.with_weights(m, cov=c))

    def design(self) -> np.ndarray:
        """The ``(steps, N)`` basis activations at phases ``t / (steps - 1)``."""
        return self._p.design()

    def activations(self, z: ArrayLike) -> np.ndarray:
        """Basis activations at phases ``z``: ``(len(z), N)``."""
        return self._p.activations(np.atleast_1d(array(z, "z")))

    # -- properties ---------------------------------------------------------

    @property
    def weight_mean(self) -> np.ndarray:
        """Mean of the weights (``D N``, DoF-major)."""
        return self._p.weight_mean

    @property
    def weight_cov(self) -> np.ndarray:
        """Covariance of the weights, ``(D N, D N)`` (diagonal after PRO)."""
        return self._p.weight_cov

    @property
    def weight_var(self) -> np.ndarray:
        """Variances of the weights (the covariance's diagonal)."""
        return self._p.weight_var

    @property
    def is_diagonal(self) -> bool:
        """True when the covariance is stored as variances only (PRO, RWPO)."""
        return self._p.is_diagonal

    @property
    def n_dims(self) -> int:
        """Number of DoFs ``D``."""
        return self._p.n_dims

    @property
    def n_basis(self) -> int:
        """Basis functions per DoF ``N``."""
        return self._p.n_basis

    @property
    def n_weights_per_dim(self) -> int:
        """``n_basis`` under movement_primitives' name."""
        return self._p.n_basis

    @property
    def n_weights(self) -> int:
        """Number of weights ``D N``."""
        return self._p.n_dims * self._p.n_basis

    @property
    def steps(self) -> int:
        """Time steps ``T`` of a trajectory."""
        return self._p.steps

    @property
    def width(self) -> float:
        """Width (standard deviation, phase units) of the basis functions."""
        return self._p.width

    @property
    def centers(self) -> np.ndarray:
        """Centers of the basis functions (phase units)."""
        return self._p.centers

    @property
    def dof_names(self) -> List[str]:
        """Names of the DoFs."""
        return list(self._p.dof_names)

    def __repr__(self) -> str:
        cov = "diagonal" if self.is_diagonal else "full"
        return (
            f"ProMP(n_dims={self.n_dims}, n_basis={self.n_basis}, steps={self.steps}, "
            f"width={self.width:g}, cov={cov})"
        )
