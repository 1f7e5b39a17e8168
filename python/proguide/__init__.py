"""proguide: trajectory distributions (ProMPs), PRO policy search, GP
mappings from environments to trajectory distributions, robot models and
virtual guides (Ewerton et al. 2019, "Learning Trajectory Distributions for
Assisted Teleoperation and Path Planning"), computed by the Rust library.

The main entry points:

* :class:`ProMP` — fit from demonstrations, mean / variance / covariance,
  sampling, conditioning on via points, ProMP JSON files;
* :func:`optimize` — PRO, RWR, RWPO on built-in objectives
  (:mod:`proguide.objectives`) or Python callables;
* :func:`train` and :class:`Mapping` — the self-improvement loop and the
  mapping model files of ``proguide train`` (one GP per mode: each way past
  each obstacle); :class:`Trainer` and :func:`run_job` — the batched loop's
  jobs for any executor or cluster (docs/scale.md);
* :class:`Robot` — URDF kinematics and dynamics; :class:`Guide` — the
  teleoperation guide; :class:`MappedGuide` (:meth:`Mapping.guide`) — the
  guide of a mapping that follows the operator's mode.

Errors are ``ValueError`` (shapes, values, malformed files), ``OSError``
(files that cannot be read or written) and :class:`ObjectiveError` (a Python
objective raised), each naming the parameter, file or objective.
"""

from . import objectives
from ._guide import Guide, MappedGuide
from ._mapping import Alternative, Mapping, Trainer, run_job, train
from ._native import __version__
from ._optimize import ObjectiveError, OptimizeResult, optimize
from ._promp import Demos, ProMP, movement_primitives_width, read_demos
from ._robot import IkResult, Robot

__all__ = [
    "Alternative",
    "Demos",
    "Guide",
    "IkResult",
    "Mapping",
    "MappedGuide",
    "ObjectiveError",
    "OptimizeResult",
    "ProMP",
    "Robot",
    "Trainer",
    "__version__",
    "movement_primitives_width",
    "objectives",
    "optimize",
    "read_demos",
    "run_job",
    "train",
]
