"""The whole scenario: the supermarket, the robot, the kit to collect and the people around."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator
from pydantic.types import Strict

from kittingbot.config.schema import checks
from kittingbot.config.schema.fields import F64, Name, StrictModel, fail
from kittingbot.config.schema.sections import (
    Container,
    Kit,
    PlacementNoise,
    Robot,
    Room,
    Sensors,
    SimSettings,
    Table,
    Worker,
)
from kittingbot.core.transforms import se2_to_T


class Scenario(StrictModel):
    """A complete scenario: the supermarket, the robot, the kit to collect and the people around.

    Checked on top of each field's type and range: unique names; tables inside the room and apart;
    each container on a known table, its footprint (KLT outer size, grown by its worst-case jitter)
    on the table top and clear of its neighbours; the robot's footprint at the start inside the
    room and off the tables; workers' waypoints inside the room and their paths clear of the tables
    (by WORKER_RADIUS_M); a reach into a known container within WORKER_REACH_M of the last
    waypoint; enough parts in stock for the kit; sensor rates no faster than the physics.
    """

    name: Name
    """Short name of the scenario."""
    description: Annotated[str, Strict()] = ""
    """One or two sentences for people."""
    seed: Annotated[int, Strict(), Field(ge=0)] = 0
    """Default seed of the scenario's randomness (placement jitter, sensor noise)."""
    room: Room
    """The room."""
    tables: Annotated[tuple[Table, ...], Field(min_length=1)]
    """Tables, each fully inside the room, not overlapping."""
    containers: Annotated[tuple[Container, ...], Field(min_length=1)]
    """Containers, each fully on its table for every jitter draw, not overlapping."""
    robot: Robot = Robot()
    """Initial robot state; default at the room centre in the home configuration."""
    kit: Kit
    """The kit to collect."""
    workers: tuple[Worker, ...] = ()
    """Simulated people; default none."""
    sensors: Sensors = Sensors()
    """Sensor settings; default noisy sensors at 10 Hz cameras and 12.5 Hz lasers."""
    sim: SimSettings = SimSettings()
    """Physics settings; default 2 ms timestep, 100 Hz control, not real time."""

    def table(self, name: str) -> Table:
        """The table called ``name`` (KeyError if none)."""
        for t in self.tables:
            if t.name == name:
                return t
        raise KeyError(name)

    def container(self, name: str) -> Container:
        """The container called ``name`` (KeyError if none)."""
        for c in self.containers:
            if c.name == name:
                return c
        raise KeyError(name)

    def T_world_container(self, name: str, noise: PlacementNoise | None = None) -> F64:
        """Pose (4, 4) of the container frame (rim top centre) in world, nominal or with noise."""
        c = self.container(name)
        n = noise or PlacementNoise(0.0, 0.0, 0.0)
        T_table_container = se2_to_T(
            c.offset_m[0] + n.dx_m, c.offset_m[1] + n.dy_m, c.yaw + n.dyaw, c.size.outer_m[2]
        )
        return self.table(c.table).T_world_table @ T_table_container

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        fail(
            checks.unique_names("tables", [t.name for t in self.tables], "table")
            + checks.unique_names("containers", [c.name for c in self.containers], "container")
            + checks.unique_names("workers", [w.name for w in self.workers], "worker")
            + checks.tables(self.room, self.tables)
            + checks.containers(self.tables, self.containers)
            + checks.robot_start(self.room, self.tables, self.robot)
            + checks.workers(self.room, self.tables, self.containers, self.workers)
            + checks.kit_slots(self.kit, self.robot)
            + checks.kit_stock(self.containers, self.kit)
            + checks.sensor_rates(self.sensors, self.sim)
        )
        return self
