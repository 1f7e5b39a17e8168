"""Robot: serial arms from URDF files (kinematics, dynamics, IK)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, List, Optional

import numpy as np

from . import _native
from ._promp import PathLike
from ._util import array, number, path


@dataclass(frozen=True)
class IkResult:
    """The outcome of :meth:`Robot.ik`."""

    q: np.ndarray
    """Joint positions (within the joint limits)."""
    converged: bool
    """True when the tolerances (1e-5 m, 1e-4 rad) were met."""
    position_error: float
    """Remaining position error (m)."""
    rotation_error: float
    """Remaining orientation error (rad)."""
    iterations: int
    """Iterations used (at most 200)."""


class Robot:
    """A serial chain from the URDF's root link to a tip link, with the
    inertia of every moving body. Conventions (docs/robot.md): joint vectors
    base to tip; everything in the base frame; gravity ``(0, 0, -9.81)``."""

    __slots__ = ("_r",)

    def __init__(self, native: "_native.Robot") -> None:
        if not isinstance(native, _native.Robot):
            raise TypeError("Robot() is built by Robot.builtin or Robot.from_urdf")
        self._r = native

    @classmethod
    def builtin(cls, name: str = "iiwa14", tip: Optional[str] = None) -> "Robot":
        """A built-in robot: ``"iiwa14"`` (KUKA LBR iiwa 14, tip
        ``lbr_iiwa_link_7``) or ``"panda"`` (Franka Panda, tip ``panda_link8``)."""
        return cls(_native.Robot.builtin(str(name), tip))

    @classmethod
    def from_urdf(cls, file: PathLike, tip: Optional[str] = None) -> "Robot":
        """A robot from a URDF file, to ``tip`` (default: the only end link)."""
        return cls(_native.Robot.from_urdf(path(file, "file"), tip))

    def fk(self, q: Any, link: Optional[str] = None, tool_length: float = 0.0) -> np.ndarray:
        """Pose ``(4, 4)`` of the tip (or of a tool ``tool_length`` along the
        tip's z axis), or of any ``link`` on the chain, in the base frame."""
        return self._r.fk(array(q, "q", 1), link, number(tool_length, "tool_length"))

    def jacobian(self, q: Any) -> np.ndarray:
        """Geometric Jacobian ``(6, n)``: linear rows first, at the tip's
        origin, in the base frame (Pinocchio's LOCAL_WORLD_ALIGNED)."""
        return self._r.jacobian(array(q, "q", 1))

    def rnea(self, q: Any, qd: Any, qdd: Any) -> np.ndarray:
        """Inverse dynamics: the joint torques ``(n,)`` for positions,
        velocities and accelerations (recursive Newton-Euler)."""
        return self._r.rnea(array(q, "q", 1), array(qd, "qd", 1), array(qdd, "qdd", 1))

    def mass(self, q: Any) -> np.ndarray:
        """Joint-space mass matrix ``(n, n)`` (composite rigid body algorithm)."""
        return self._r.mass(array(q, "q", 1))

    def ik(
        self,
        pose: Any,
        q0: Any = None,
        tool_length: float = 0.0,
        tool_down: bool = False,
    ) -> IkResult:
        """Inverse kinematics (damped least squares, joint limits enforced)
        from ``q0`` (default: the middle of every joint's range). ``pose``:
        the target ``(4, 4)`` pose of the tool frame (``tool_length`` along
        the tip's z axis), or with ``tool_down=True`` a position ``(3,)`` with
        the tool's z axis pointing down (free to turn about it)."""
        p = array(pose, "pose")
        if tool_down:
            p = p.reshape(1, -1) if p.ndim == 1 else p
        if p.ndim != 2:
            raise ValueError(f"pose: expected a (4, 4) matrix, got shape {tuple(p.shape)}")
        seed = None if q0 is None else array(q0, "q0", 1)
        d = self._r.ik(p, seed, number(tool_length, "tool_length"), bool(tool_down))
        return IkResult(
            q=d["q"],
            converged=bool(d["converged"]),
            position_error=float(d["position_error"]),
            rotation_error=float(d["rotation_error"]),
            iterations=int(d["iterations"]),
        )

    @property
    def dof(self) -> int:
        """Number of joints ``n``."""
        return self._r.dof

    @property
    def name(self) -> str:
        """The URDF's robot name."""
        return self._r.name

    @property
    def base(self) -> str:
        """The base (root) link."""
        return self._r.base

    @property
    def tip(self) -> str:
        """The tip link."""
        return self._r.tip

    @property
    def joint_names(self) -> List[str]:
        """Joint names, base to tip."""
        return list(self._r.joint_names)

    @property
    def links(self) -> List[str]:
        """Links on the chain (for ``fk(q, link=...)``)."""
        return list(self._r.links)

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (``-inf`` for continuous joints)."""
        return self._r.lower

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (``inf`` for continuous joints)."""
        return self._r.upper

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, base={self.base!r}, tip={self.tip!r}, dof={self.dof})"
