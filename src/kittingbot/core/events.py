"""What a mission reports as it goes (detections, segments, grasps, base paths, FSM states), for
whoever listens — a recorder, a viewer — through an :class:`EventSink`; no-op by default.

The events are plain geometry in the world frame (numpy only), so that any layer can report
without knowing who listens and a listener needs no algorithm's records. Stamps are robot time
in s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class ContainerSeen:
    """A detected container: ``T_world_box`` (4, 4) the rim-top frame (centre of the rim's top
    face, z up), ``size`` (3,) outer length, width, height in m, ``confidence`` in [0, 1]."""

    name: str
    T_world_box: F64
    size: F64
    confidence: float


@dataclass(frozen=True)
class ContainersDetected:
    """The containers one camera frame showed (best first; empty when none was found)."""

    stamp: float
    containers: tuple[ContainerSeen, ...]


@dataclass(frozen=True)
class PartSeen:
    """A segmented part: its ``label`` and content points ``points_world`` (n, 3) in m."""

    label: str
    points_world: F64


@dataclass(frozen=True)
class GraspSeen:
    """A ranked grasp: TCP pose ``T_world_grasp`` (4, 4, z = approach), ``score`` in [0, 1],
    the fingers' expected ``width`` in m."""

    T_world_grasp: F64
    score: float
    width: float


@dataclass(frozen=True)
class ContentSegmented:
    """A container's content as one wrist frame showed it: the parts and the grasps on them,
    best first."""

    stamp: float
    parts: tuple[PartSeen, ...]
    grasps: tuple[GraspSeen, ...]


@dataclass(frozen=True)
class BasePathPlanned:
    """A global path of the base: ``poses_world`` (n, 3) as x, y in m and yaw in rad."""

    stamp: float
    poses_world: F64


@dataclass(frozen=True)
class StateEntered:
    """A mission step: the FSM ``state`` entered (or finished, with its ``outcome``) for task
    ``task`` (−1: none), ``detail`` a sentence (e.g. why it failed)."""

    stamp: float
    state: str
    task: int
    outcome: str = ""
    detail: str = ""


Event = ContainersDetected | ContentSegmented | BasePathPlanned | StateEntered


class EventSink(Protocol):
    """Receives a mission's events in the order they happen."""

    def emit(self, event: Event) -> None:
        """Take one event."""
        ...


class NoEvents:
    """The default sink: drops every event."""

    def emit(self, event: Event) -> None:
        """Drop ``event``."""
