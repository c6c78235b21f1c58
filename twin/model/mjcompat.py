"""MuJoCo calls whose Python signature differs between the supported releases (pyproject's range).

``mj_fullM``: up to 3.9 it is ``mj_fullM(m, dst, M)`` with ``M = d.qM``, the legacy sparse
inertia; from 3.10 it is ``mj_fullM(m, d, dst)``, and 4.x has no ``d.qM``. Which one this MuJoCo
has is found once, at import, on an empty model: the binding rejects the other form with a
``TypeError`` before doing any work.

Everything else the twin calls has one form over the range. The floor is 3.3.1: the generated
models clamp the drive's actuators with a fixed tendon's ``actuatorfrcrange``
(:mod:`twin.model.mjcf`), which MuJoCo 3.3.0 and earlier refuse; 3.3.x needs
``actuatorfrclimited="true"`` written out beside it, which 4.x infers with ``autolimits``.
"""

from __future__ import annotations

import mujoco
import numpy as np


def _takes_data() -> bool:
    m = mujoco.MjModel.from_xml_string("<mujoco/>")
    try:
        mujoco.mj_fullM(m, mujoco.MjData(m), np.zeros((0, 0)))
    except TypeError:
        return False
    return True


_FULLM_TAKES_DATA = _takes_data()


def full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The dense nv x nv joint-space inertia matrix of ``data`` (after ``mj_forward``)."""
    dst = np.zeros((model.nv, model.nv))
    if _FULLM_TAKES_DATA:
        mujoco.mj_fullM(model, data, dst)
    else:
        mujoco.mj_fullM(model, dst, data.qM)
    return dst
