"""Guide: the virtual guide of assisted teleoperation (paper §5.1, §5.4)."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence

from . import _native
from ._promp import ProMP
from ._util import array, jsonable, number

if TYPE_CHECKING:
    from ._mapping import Mapping


class Guide:
    """A virtual guide from a 2-D, 3-D or 6-D pose ProMP: a force towards the
    mean trajectory at the closest phase, stiff where the demonstrations
    agree (small variance) and soft where they vary, and for a pose ProMP a
    torque towards the mean orientation (docs/guide-protocol.md).

    ``gains``: the force law's settings, by the names of the command line's
    flags without dashes (``k_ref`` 500 N/m, ``sigma_ref`` 0.01 m, ``k_min``,
    ``k_max``, ``damping``, ``f_max``, ``kr_ref``, ``sigma_r_ref``,
    ``tau_max``, ``window``, ``reacquire``) and the other fields of the
    library's ``GuideConfig`` (``sigma_floor``, ``kr_min``, ``kr_max``,
    ``sigma_r_floor``, ``damping_r``, ``grid``). ``q_ref``: the reference
    orientation ``(w, x, y, z)`` of a pose ProMP's rotation vectors (default:
    the ProMP file's ``orientation_ref``, else the identity).
    """

    __slots__ = ("_g",)

    def __init__(self, promp: ProMP, q_ref: Optional[Sequence[float]] = None, **gains: Any) -> None:
        if not isinstance(promp, ProMP):
            raise TypeError(f"promp: expected a proguide.ProMP, got {type(promp).__name__}")
        q = None if q_ref is None else [float(x) for x in array(q_ref, "q_ref", 1)]
        self._g = _native.Guide(promp._p, json.dumps(jsonable(gains)), q)

    def eval(
        self,
        pos: Sequence[float],
        quat: Optional[Sequence[float]] = None,
        vel: Optional[Sequence[float]] = None,
        prev_phase: Optional[float] = None,
    ) -> Dict[str, Any]:
        """Evaluate at a device position (2 or 3 values), with its
        orientation ``(w, x, y, z)`` for a pose guide, its velocity (damping
        across the mean) and the previous evaluation's phase (the search
        stays near it). Returns the dict ``proguide guide eval`` prints:
        ``force``, ``torque``, ``phase``, ``stiffness``, ``min_stiffness``,
        ``directions``, ``stiffness_matrix``, ``rot_stiffness``, ``mean``,
        ``tangent``, ``distance``, ``angle``, ``saturated``."""
        p = [float(x) for x in array(pos, "pos", 1)]
        q = None if quat is None else [float(x) for x in array(quat, "quat", 1)]
        v = None if vel is None else [float(x) for x in array(vel, "vel", 1)]
        z = None if prev_phase is None else number(prev_phase, "prev_phase")
        return self._g.eval(p, q, v, z)

    @property
    def positions(self) -> int:
        """Position DoFs (2 or 3)."""
        return self._g.positions

    @property
    def has_orientation(self) -> bool:
        """True for a 6-D pose guide."""
        return self._g.has_orientation

    @property
    def settings(self) -> Dict[str, Any]:
        """The force law's settings in effect."""
        return self._g.settings

    def __repr__(self) -> str:
        return f"Guide(positions={self.positions}, orientation={self.has_orientation})"


class MappedGuide:
    """The virtual guide of a mapping at an environment, following the mode
    the operator is in: what ``proguide guide serve --model`` serves, for a
    device loop of your own (:meth:`Mapping.guide`).

    With one GP per way past the obstacles, the guide keeps the device's
    recent positions and scores each mode by their likelihood under that
    mode's distribution; another mode takes over only when it explains them
    clearly better (hysteresis), joined to the device by the clear-ahead
    rule (conditioned on the device, refused when its mean ahead would lead
    into an obstacle). The switch is computed inside the :meth:`eval` call
    whose position asks for it (a fraction of a millisecond for the arm) and
    acts from the next call. A mapping of one mode gives its guide, as
    :class:`Guide` of :meth:`Mapping.query` would. ``gains`` as for
    :class:`Guide`, over the model's task's re-acquisition and end-capture
    lengths (the arm's 0.03 and 0.05 m), as ``guide serve --model`` does.

    ``select``: the mode choice's settings, a dict of ``window`` (recent
    positions in the likelihood, 30), ``every`` (a position is recorded
    every this many evaluations, 10), ``obs_sd`` (spread added to each
    mode's, in the guide's units, 0.01), ``hysteresis`` (the log-likelihood
    margin a mode needs to take over, 10), ``min_positions`` (5) and
    ``retry`` (evaluations between new joins while the acting guide is not
    clear of the obstacles, 50). The defaults suit a 1 kHz device loop (the
    window spans 0.3 s); at 50 Hz, ``{"every": 1, "window": 15, "retry": 3}``
    spans the same time, as the workbench does.
    """

    __slots__ = ("_g",)

    def __init__(
        self,
        mapping: "Mapping",
        env: Sequence[float],
        select: Optional[Dict[str, Any]] = None,
        **gains: Any,
    ) -> None:
        from ._mapping import Mapping

        if not isinstance(mapping, Mapping):
            raise TypeError(f"mapping: expected a proguide.Mapping, got {type(mapping).__name__}")
        if select is not None and not isinstance(select, dict):
            raise TypeError(f"select: expected a dict of settings, got {type(select).__name__}")
        e = [float(x) for x in array(env, "env", 1)]
        self._g = _native.MappedGuide(
            mapping._m, e, json.dumps(jsonable(gains)), json.dumps(jsonable(select or {}))
        )

    def set_env(self, env: Sequence[float]) -> None:
        """A new environment (an obstacle or the target moved): every mode is
        inferred again and the mode of the device's recent positions takes
        over, joined to the device."""
        self._g.set_env([float(x) for x in array(env, "env", 1)])

    def eval(
        self,
        pos: Sequence[float],
        vel: Optional[Sequence[float]] = None,
        prev_phase: Optional[float] = None,
    ) -> Dict[str, Any]:
        """Evaluate at a device position (2 or 3 values), with its velocity
        and the previous evaluation's phase: the dict of :meth:`Guide.eval`,
        and ``mode``, the name of the mode whose guide gave the force."""
        p = [float(x) for x in array(pos, "pos", 1)]
        v = None if vel is None else [float(x) for x in array(vel, "vel", 1)]
        z = None if prev_phase is None else number(prev_phase, "prev_phase")
        return self._g.eval(p, v, z)

    @property
    def mode(self) -> str:
        """The acting mode's name (e.g. ``"cylinder:left"``)."""
        return self._g.mode

    @property
    def modes(self) -> List[str]:
        """The modes' names, best-scored first at the current environment."""
        return list(self._g.modes)

    @property
    def switches(self) -> int:
        """How many times another mode took over."""
        return self._g.switches

    @property
    def positions(self) -> int:
        """Position DoFs (2 or 3)."""
        return self._g.positions

    @property
    def settings(self) -> Dict[str, Any]:
        """The force law's settings in effect: the library's defaults with the
        model's task's re-acquisition and end-capture lengths (the arm's 0.03
        and 0.05 m, as ``guide serve --model``), then ``gains``."""
        return self._g.settings

    def __repr__(self) -> str:
        return f"MappedGuide(mode={self.mode!r}, modes={self.modes}, switches={self.switches})"
