"""The frames of a machine's run for its bag's scene (:mod:`feed_axis_sim.bag.scene` writes them):
the URDF rendered with the run's parameters, its joints at the recorded axis positions, and the
TCP frames ``tcp_nominal`` / ``tcp_actual`` (nominal + ``ros.tcp_magnification`` x deviation)."""
from __future__ import annotations

from typing import Sequence, Union

import numpy as np

from feed_axis_sim.bag.scene import Frame
from feed_axis_sim.description.kinematics import UrdfJoint, UrdfTree, quaternion
from feed_axis_sim.description.model import TCP_ACTUAL, TCP_NOMINAL
from feed_axis_sim.params import RunConfig
from feed_axis_sim.typing import FloatArray

__all__ = ["SceneFrames", "run_scene", "tcp_frames"]

Vector = Union[Sequence[float], FloatArray]


def _frame(j: UrdfJoint, q: float) -> Frame:
    t, R = j.transform(q)
    return Frame(j.parent, j.child, (float(t[0]), float(t[1]), float(t[2])), quaternion(R))


class SceneFrames:
    """The frames of one machine's run (pure computation; :class:`SceneWriter` writes them).

    Parameters
    ----------
    cfg : RunConfig
        The run's configuration (joint names, base frame, magnification, rates).
    urdf : str
        The machine's URDF (:func:`feed_axis_sim.description.render`).
    """

    def __init__(self, cfg: RunConfig, urdf: str) -> None:
        self.urdf = urdf
        self.tree = UrdfTree(urdf)
        self.base = cfg.ros.frame_id
        if self.tree.root != self.base:
            raise ValueError(f"the URDF's root link is '{self.tree.root}', the run's frame_id '{self.base}'")
        self.joint_names = tuple(cfg.ros.joint_names)
        moving = {j.name for j in self.tree.moving}
        if moving != set(self.joint_names):
            raise ValueError(f"the URDF's prismatic joints {sorted(moving)} are not ros.joint_names {self.joint_names}")
        self.magnification = cfg.ros.tcp_magnification
        r = cfg.rates
        # the rate of joint_states, as robot_state_publisher would publish from it
        self.state_every = max(1, r.control_hz // r.joint_states_hz)
        self.deviation_every = max(1, r.monitor_hz // r.joint_states_hz)

    def static_frames(self) -> list[Frame]:
        """The URDF's fixed joints."""
        return [_frame(j, 0.0) for j in self.tree.fixed]

    def joint_frames(self, positions: Vector) -> list[Frame]:
        """The URDF's prismatic joints at the axis positions [m] (in ``ros.joint_names`` order)."""
        q = dict(zip(self.joint_names, (float(p) for p in positions)))
        return [_frame(j, q[j.name]) for j in self.tree.moving]

    def tcp_frames(self, nominal: Vector, deviation: Vector) -> list[Frame]:
        """``tcp_nominal`` and ``tcp_actual`` (:func:`tcp_frames`)."""
        return tcp_frames(self.base, self.magnification, nominal, deviation)


def tcp_frames(base: str, magnification: float, nominal: Vector, deviation: Vector) -> list[Frame]:
    """``tcp_nominal`` at the nominal TCP [m] and ``tcp_actual`` at nominal + magnification x
    deviation [m], both children of ``base``, unrotated."""
    nom = np.asarray(nominal, dtype=float)
    act = nom + magnification * np.asarray(deviation, dtype=float)
    ident = (0.0, 0.0, 0.0, 1.0)
    return [Frame(base, TCP_NOMINAL, (float(nom[0]), float(nom[1]), float(nom[2])), ident),
            Frame(base, TCP_ACTUAL, (float(act[0]), float(act[1]), float(act[2])), ident)]


def run_scene(cfg: RunConfig) -> tuple[SceneFrames | None, str]:
    """The frames of the run of ``cfg``, or None and why the bag will have no scene (xacro not
    installed, a description the file cannot give)."""
    from feed_axis_sim.description.model import render
    from feed_axis_sim.params import ParameterError
    try:
        return SceneFrames(cfg, render(cfg)), ""
    except ImportError as err:
        return None, f"no robot_description or tf in the bag: {err.name or 'xacro'} is not installed"
    except (ParameterError, ValueError) as err:
        return None, f"no robot_description or tf in the bag: {err}"
