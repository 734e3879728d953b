"""The pydantic base class of every scenario section: unknown keys and NaN/inf are errors."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class Strict(BaseModel):
    """Frozen, ``extra="forbid"``, finite floats only."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, defer_build=True)
