"""Objectives for :func:`proguide.optimize` (lower is better).

The built-in kinds are those of a task file's ``[[objective]]`` tables
(docs/formats.md): give them as these small classes or as the same dicts
(``{"kind": "end", "point": [1, 2], "add": [{"kind": "length", "weight": 0.1}]}``).
A Python objective is any callable taking a batch of trajectories
``(S, steps, D)`` and returning ``S`` costs; wrap it in :class:`Custom` to
give it a name.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from ._util import jsonable

__all__ = [
    "Objective",
    "Start",
    "End",
    "Via",
    "ViaAt",
    "Walls",
    "Clearance",
    "Length",
    "Jerk",
    "DirectPath",
    "Custom",
]

Term = Tuple[float, "Objective"]


class Objective:
    """A built-in objective: its ``kind``, parameters, an optional unique
    ``name`` (default: the kind, numbered when it repeats) and additive
    terms ``add`` (``(weight, objective)`` pairs: the cost is
    ``o + sum weight * term``)."""

    kind: str = ""

    def __init__(
        self,
        kind: Optional[str] = None,
        *,
        name: Optional[str] = None,
        add: Sequence[Term] = (),
        **params: Any,
    ) -> None:
        if kind is not None:
            self.kind = kind
        if not self.kind:
            raise ValueError("kind: an objective needs a kind")
        self.name = name
        self.params: Dict[str, Any] = {k: v for k, v in params.items() if v is not None}
        self.add: Tuple[Term, ...] = tuple((float(w), t) for w, t in add)

    def plus(self, weight: float, term: "Objective") -> "Objective":
        """This objective with one more additive term ``weight * term``."""
        o = Objective(self.kind, name=self.name, add=self.add + ((weight, term),), **self.params)
        o.__class__ = self.__class__
        return o

    def to_spec(self) -> Dict[str, Any]:
        """The task-file table of this objective, as a dict."""
        spec: Dict[str, Any] = {"kind": self.kind}
        spec.update(jsonable(self.params))
        if self.name is not None:
            spec["name"] = self.name
        if self.add:
            terms = []
            for w, t in self.add:
                if not isinstance(t, Objective):
                    raise TypeError("add: terms must be built-in objectives")
                if t.add:
                    raise ValueError("add: additive terms cannot have terms of their own")
                d = {"kind": t.kind, **jsonable(t.params), "weight": w}
                terms.append(d)
            spec["add"] = terms
        return spec

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.to_spec()!r})"


class Start(Objective):
    """``|tau(0) - point|``."""

    kind = "start"

    def __init__(self, point: Sequence[float], *, name: Optional[str] = None, add: Sequence[Term] = ()):
        super().__init__(name=name, add=add, point=point)


class End(Objective):
    """``|tau(T-1) - point|``."""

    kind = "end"

    def __init__(self, point: Sequence[float], *, name: Optional[str] = None, add: Sequence[Term] = ()):
        super().__init__(name=name, add=add, point=point)


class Via(Objective):
    """``min_t |tau_dofs(t) - point|`` (all DoFs when ``dofs`` is None)."""

    kind = "via"

    def __init__(
        self,
        point: Sequence[float],
        dofs: Optional[Sequence[int]] = None,
        *,
        name: Optional[str] = None,
        add: Sequence[Term] = (),
    ):
        super().__init__(name=name, add=add, point=point, dofs=dofs)


class ViaAt(Objective):
    """``|tau(phase) - point|`` at a fixed phase in ``[0, 1]``."""

    kind = "via_at"

    def __init__(
        self, point: Sequence[float], phase: float, *, name: Optional[str] = None, add: Sequence[Term] = ()
    ):
        super().__init__(name=name, add=add, point=point, phase=phase)


class Walls(Objective):
    """Minus the smallest signed distance to the particle task's wall with a
    hole, ``env = [x_c, y_c, x_g, y_g]`` (2-D trajectories)."""

    kind = "walls"

    def __init__(self, env: Sequence[float], *, name: Optional[str] = None, add: Sequence[Term] = ()):
        super().__init__(name=name, add=add, env=env)


class Clearance(Objective):
    """``max(-min_t |tau_dofs(t) - point|, -clip)``: keep away from a point."""

    kind = "clearance"

    def __init__(
        self,
        point: Sequence[float],
        clip: Optional[float] = None,
        dofs: Optional[Sequence[int]] = None,
        *,
        name: Optional[str] = None,
        add: Sequence[Term] = (),
    ):
        super().__init__(name=name, add=add, point=point, clip=clip, dofs=dofs)


class Length(Objective):
    """Sum of the step lengths."""

    kind = "length"

    def __init__(self, dofs: Optional[Sequence[int]] = None, *, name: Optional[str] = None, add: Sequence[Term] = ()):
        super().__init__(name=name, add=add, dofs=dofs)


class Jerk(Objective):
    """Mean magnitude of the third finite difference per step."""

    kind = "jerk"

    def __init__(self, dofs: Optional[Sequence[int]] = None, *, name: Optional[str] = None, add: Sequence[Term] = ()):
        super().__init__(name=name, add=add, dofs=dofs)


class DirectPath(Objective):
    """Mean distance to the straight line from ``from_`` to ``to``."""

    kind = "direct_path"

    def __init__(
        self,
        from_: Sequence[float],
        to: Sequence[float],
        *,
        name: Optional[str] = None,
        add: Sequence[Term] = (),
    ):
        super().__init__(name=name, add=add, to=to)
        self.params["from"] = from_


class Custom:
    """A Python objective with a name: ``fn(trajectories)`` gets an array
    ``(S, steps, D)`` (one batch of sampled trajectories; ``S`` varies
    between calls; a view whose DoFs are each a contiguous ``(S, steps)``
    block, not C order) and returns ``S`` finite costs."""

    def __init__(self, fn: Callable[[np.ndarray], Any], name: Optional[str] = None) -> None:
        if not callable(fn):
            raise TypeError("Custom: fn must be callable")
        self.fn = fn
        self.name = name

    def __call__(self, trajectories: np.ndarray) -> Any:
        return self.fn(trajectories)

    def __repr__(self) -> str:
        return f"Custom({self.fn!r}, name={self.name!r})"


ObjectiveLike = Union[Objective, Dict[str, Any], Custom, Callable[[np.ndarray], Any]]
