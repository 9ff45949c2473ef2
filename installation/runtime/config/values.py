"""How a technician writes a config value, and how a value is shown back in a message.

The leaf of the config package: every section module builds on :class:`Section` and writes its
messages with :func:`toml_value` and :func:`show_value`, so a value reads the same wherever it
is quoted, in the TOML the technician would type (``"v4l2:0"``, ``true``, ``[1920, 1080]``).
"""
from __future__ import annotations

import datetime as dt
import json
from pathlib import Path
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Strict
from pydantic_core import PydanticCustomError

MAX_SIDE = 8192  # pixels of a picture side: 8K fits; more is a typo (and gigabytes of frame)

FilePath = Annotated[Path, Strict(False), AfterValidator(lambda p: p.expanduser())]


class Section(BaseModel):
    # allow_inf_nan=False: a NaN passes every bound (all comparisons are false) and an infinity
    # passes every lower bound; neither is a setting anyone means
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True,
                              arbitrary_types_allowed=True, allow_inf_nan=False)


def keyed_error(key: str, message: str) -> PydanticCustomError:
    """An error a section validator raises about one of its keys (pydantic would name the
    section)."""
    return PydanticCustomError("keyed", "{message}", {"key": key, "message": message})


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (str, Path, dt.time)):
        return json.dumps(value.strftime("%H:%M") if isinstance(value, dt.time) else str(value))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return repr(value)


def show_value(value: Any) -> str:
    """A value as the user wrote it, with its TOML type: ``"yes" (a string)``."""
    kind = ("a boolean" if isinstance(value, bool) else "an integer" if isinstance(value, int)
            else "a number" if isinstance(value, float) else "a string" if isinstance(value, str)
            else "a list" if isinstance(value, list) else "a table" if isinstance(value, dict)
            else type(value).__name__)
    return f"{toml_value(value)} ({kind})"
