"""Field types and the strict base model of every configuration file, and the error helper of
the cross-field checks."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from pydantic.types import Strict, StringConstraints
from pydantic_core import InitErrorDetails, PydanticCustomError

F64 = NDArray[np.float64]
Loc = tuple[str | int, ...]
"""Location of a field relative to the validated model (as pydantic's ``loc``)."""

EPS = 1e-9
"""Tolerance (m, or unitless) of the geometric checks."""

PartKind = Literal["es1", "es2", "pipe"]
"""Part kinds of the paper: Engine Support 1 and 2 (slotted containers) and the Engine Pipe."""
Name = Annotated[
    str, Strict(), StringConstraints(pattern=r"^[a-z][a-z0-9_]*$", min_length=1, max_length=32)
]
Metres = Annotated[float, Strict()]
Degrees = Annotated[float, Strict(), Field(ge=-360.0, le=360.0)]
Vec2 = tuple[Metres, Metres]


def fail(errors: list[tuple[Loc, str]]) -> None:
    """Raise a ValidationError with each (loc, reason); loc is relative to the validated model."""
    if errors:
        raise ValidationError.from_exception_data(
            "Scenario",
            [
                InitErrorDetails(
                    type=PydanticCustomError("scenario", "{reason}", {"reason": reason}),
                    loc=loc,
                    input=None,
                )
                for loc, reason in errors
            ],
        )


class StrictModel(BaseModel):
    """Base of every schema model: frozen, unknown keys rejected, finite numbers, field docstrings
    as descriptions."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, use_attribute_docstrings=True
    )
