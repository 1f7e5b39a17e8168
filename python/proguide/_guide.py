"""Guide: the virtual guide of assisted teleoperation (paper §5.1, §5.4)."""

from __future__ import annotations

import json
from typing import Any, Dict, Optional, Sequence

from . import _native
from ._promp import ProMP
from ._util import array, jsonable, number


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
