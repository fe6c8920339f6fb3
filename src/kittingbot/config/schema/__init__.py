"""Typed scenario schema: the supermarket, its containers and parts, the robot, the kit and people.

Conventions of a scenario file:

- SI units; every field name ends with its unit (``_m``, ``_s``, ``_hz``, ``_mps``). Angles are in
  degrees in the file (fields ending ``_deg``) for people; each model exposes the same angle in
  radians as a property without the suffix (``Table.yaw``, ``Robot.arm``), which code uses.
- World frame: z up, floor at z = 0, origin at the room centre; the room interior spans
  ``±size_m / 2``; walls stand outside the interior.
- Table frame: origin at the centre of the top surface, x along the table's length, z up.
  Container frame (the twin's ``container_<name>`` body): centre of the rim's top face, x along the
  container's length, z up.

Every model is frozen and rejects unknown keys; numbers are strict (``"0.5"`` or ``true`` is not a
number) and finite. Cross-field checks (``checks``: references between sections, geometry) raise a
``ValidationError`` whose ``loc`` names the offending field, so the loader can point at its line.
:func:`schema_reference` renders every field with its type, default and description.

Modules: ``fields`` (field types, the strict base model), ``constants`` (the physical numbers the
checks use), ``geometry`` (planar rectangles), ``sections`` (one model per file section),
``scenario`` (the whole file), ``checks`` (cross-field checks), ``reference`` (the Markdown
field reference).
"""

from kittingbot.config.schema.constants import (
    KLT_MODELS,
    KLT_NAMES,
    WORKER_RADIUS_M,
    WORKER_REACH_M,
    KltSize,
)
from kittingbot.config.schema.fields import PartKind
from kittingbot.config.schema.reference import models, schema_reference
from kittingbot.config.schema.scenario import Scenario
from kittingbot.config.schema.sections import (
    BasePose,
    Compartment,
    Container,
    Insert,
    Jitter,
    Kit,
    PartLot,
    PlacementNoise,
    Ptu,
    Reach,
    Robot,
    Room,
    Sensors,
    SimSettings,
    Table,
    Worker,
)

__all__ = [
    "KLT_MODELS",
    "KLT_NAMES",
    "WORKER_RADIUS_M",
    "WORKER_REACH_M",
    "BasePose",
    "Compartment",
    "Container",
    "Insert",
    "Jitter",
    "Kit",
    "KltSize",
    "PartKind",
    "PartLot",
    "PlacementNoise",
    "Ptu",
    "Reach",
    "Robot",
    "Room",
    "Scenario",
    "Sensors",
    "SimSettings",
    "Table",
    "Worker",
    "models",
    "schema_reference",
]
