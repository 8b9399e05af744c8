"""Objects the simulated person picks up, carries and puts down: held rigidly by a palm (or both), then at rest.

A :class:`CarryingScript` records, per object, who holds it from when (:meth:`CarryingScript._grab`,
:meth:`CarryingScript._release`); the offset from its grip is fixed at the grasp, in the body frame, so a held object
turns with the body. Let go, it stays where its grip left it, or rides on another object it was put on or in (a
croissant on the plate, groceries in the bag). Objects are posed kinematically: scripts key the palm targets so
that an object lands where it should.
"""

from __future__ import annotations

import numpy as np

from lerobot_emma.human_sim.motion import Keyframes, MotionScript, MotionState, rz

__all__ = ["BOTH", "HOLDERS", "LEFT", "ON", "REST", "RIGHT", "CarryingScript"]

REST, LEFT, RIGHT, BOTH, ON = range(5)  # holders: at rest, a hand, both hands, riding on another object
HOLDERS = {"0": "at rest", "1": "left hand", "2": "right hand", "3": "both hands", "4": "on another object"}


class CarryingScript(MotionScript):
    """A motion script that carries free bodies (see the module docstring); subclasses call
    :meth:`_start_objects` before scripting and list :attr:`carried` carriers first."""

    carried: tuple[str, ...] = ()  # the objects it moves; an object another rides on comes before it

    def _start_objects(self, poses: dict[str, np.ndarray]) -> None:
        """The objects' start poses (x, y, z, qw, qx, qy, qz) by name."""
        self.start = {name: np.asarray(p[:3], dtype=float) for name, p in poses.items()}
        self.start_quat = {name: np.asarray(p[3:], dtype=float) for name, p in poses.items()}
        # name -> [(from time, holder, offset from the grip in the body frame, body yaw at the grasp, carrier)]
        self._holds = {name: [(0.0, REST, np.zeros(3), 0.0, "")] for name in poses}

    def _grab(self, name: str, t: float, holder: int, offset: np.ndarray, body_yaw: float) -> None:
        """From ``t`` on, ``name`` is held by ``holder`` (a palm, or both palms' midpoint) with ``offset`` from it
        (world axes, the body at ``body_yaw``)."""
        self._holds[name].append((t, holder, rz(np.array(-body_yaw)) @ offset, body_yaw, ""))

    def _release(self, name: str, t: float, on: str = "") -> None:
        """From ``t`` on, ``name`` rests where its grip leaves it, riding on ``on`` if given."""
        self._holds[name].append((t, ON if on else REST, np.zeros(3), 0.0, on))

    def _finish(self, keys: Keyframes, duration: float) -> None:
        super()._finish(keys, duration)
        # Where each object comes to rest when let go (relative to its carrier when it rides on one).
        self._rest: dict[tuple[str, int], tuple[np.ndarray, float]] = {}
        for name in self.carried:
            holds = self._holds[name]
            for i in range(1, len(holds)):
                t, holder, _, _, carrier = holds[i]
                if holder in (REST, ON):
                    person = self.person_at(np.array([t]))
                    pos, yaw = self._gripped(person, *holds[i - 1][1:4])
                    if carrier:
                        at, turned = self._poses(person, self.carried[: self.carried.index(name)])[carrier]
                        pos, yaw = pos - at, yaw - turned
                    self._rest[(name, i)] = (pos[0], float(yaw[0]))

    @staticmethod
    def _gripped(
        person: MotionState, holder: int, offset: np.ndarray, yaw_at_grasp: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 3) and yaw changes (N,) of an object gripped by ``holder`` with ``offset``."""
        grip = {LEFT: person.palm[:, 0], RIGHT: person.palm[:, 1], BOTH: person.palm.mean(axis=1)}[holder]
        yaw = person.body[:, 2]
        return grip + np.einsum("nij,j->ni", rz(yaw), offset), yaw - yaw_at_grasp

    def _poses(
        self, person: MotionState, names: tuple[str, ...] | None = None
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Objects' positions (N, 3) and yaw changes from their start (N,) at the person's times."""
        t, out = person.t, {}
        for name in self.carried if names is None else names:
            pos, dyaw = np.repeat(self.start[name][None], len(t), axis=0), np.zeros(len(t))
            holds = self._holds[name]
            for i, (t_from, holder, offset, yaw_at_grasp, carrier) in enumerate(holds):
                span = (t >= t_from) & (t < (holds[i + 1][0] if i + 1 < len(holds) else np.inf))
                if not span.any() or i == 0:
                    continue
                if holder in (LEFT, RIGHT, BOTH):
                    p, d = self._gripped(person, holder, offset, yaw_at_grasp)
                    pos[span], dyaw[span] = p[span], d[span]
                else:
                    rest, d = self._rest[(name, i)]
                    base = out[carrier] if carrier else (0.0, 0.0)
                    pos[span] = rest + (base[0][span] if carrier else 0.0)
                    dyaw[span] = d + (base[1][span] if carrier else 0.0)
            out[name] = (pos, dyaw)
        return out

    def holder_at(self, name: str, t: np.ndarray) -> np.ndarray:
        """Who holds ``name`` at times ``t`` (keys of :data:`HOLDERS`)."""
        times = np.array([h[0] for h in self._holds[name]])
        holders = np.array([h[1] for h in self._holds[name]])
        return holders[np.searchsorted(times, np.asarray(t, dtype=float), side="right") - 1]

    def objects_at(self, person: MotionState) -> dict[str, np.ndarray]:
        out = {}
        for name, (pos, dyaw) in self._poses(person).items():
            w, x, y, z = self.start_quat[name]
            c, s = np.cos(dyaw / 2), np.sin(dyaw / 2)  # a turn about z, then the start orientation
            quat = np.column_stack([c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w])
            out[name] = np.column_stack([pos, quat])
        return out

    def carried_truth(self, state: MotionState) -> dict[str, np.ndarray]:
        """Ground-truth frames: each object's position and holder."""
        frames = {f"{name}_position": state.objects[name][:, :3] for name in self.carried}
        return {**frames, **{f"{name}_holder": self.holder_at(name, state.t) for name in self.carried}}
