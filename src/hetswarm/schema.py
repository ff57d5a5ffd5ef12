"""The base of every config section: unknown keys and wrong types are errors, values frozen."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class Section(BaseModel):
    # unknown keys and wrong types are errors (no silent coercion of "10" to 10)
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)
