"""MuJoCo's import for headless use and the GL probe, shared by the two simulators (:mod:`deskorg.robot.sim`,
the ideal gripper, and :mod:`deskorg.robot.arm`, the Panda) so that neither imports the other for them.

mujoco itself is imported only inside these functions: ``import deskorg`` works without the ``robot`` extra.
"""

from __future__ import annotations

import os
import sys

from ..errors import MissingExtraError


def import_mujoco():
    """Import mujoco for headless use: ``MUJOCO_GL`` defaults to ``egl``, and to ``disable`` (no
    rendering) when the EGL libraries cannot even be loaded.  The backend is fixed at mujoco's first
    import, so a process that imported mujoco earlier keeps its choice."""
    if "mujoco" in sys.modules:
        return sys.modules["mujoco"]
    defaulted = "MUJOCO_GL" not in os.environ
    if defaulted:
        os.environ["MUJOCO_GL"] = "egl"
    try:
        import mujoco
    except ImportError as e:  # pragma: no cover - depends on the install
        raise MissingExtraError("simulate-robot", "robot", e.name) from e
    except Exception:  # pragma: no cover - a broken GL stack on import
        if not defaulted:
            raise
        for name in [m for m in sys.modules if m == "mujoco" or m.startswith("mujoco.")]:
            del sys.modules[name]
        os.environ["MUJOCO_GL"] = "disable"
        import mujoco
    return mujoco


_GL: list[str | None] = []  # the probe's answer, once asked


def gl_backend() -> str | None:
    """The working MuJoCo GL backend (e.g. ``"egl"``), or ``None`` when offscreen rendering fails here.

    Probed once per process: after a failed GL start MuJoCo must not try again (it can abort).
    """
    if not _GL:
        mujoco = import_mujoco()
        try:
            model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
            mujoco.Renderer(model, height=16, width=16).close()
            _GL.append(os.environ.get("MUJOCO_GL", "default"))
        except Exception:
            _GL.append(None)
    return _GL[0]
