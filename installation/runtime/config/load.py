"""Loading a config, and turning what pydantic says into one line per problem.

Apart from the sections because the messages are one concern: every pydantic error, whichever
section raised it, becomes ``FILE: dotted.key: what is wrong; what to do`` here, with the key's
default as the example where it has a plain one.
"""
from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path
from typing import get_args

from pydantic import BaseModel, ValidationError

from installation.errors import UserError
from installation.files import read_bounded
from installation.runtime.config.sections import GalleryConfig
from installation.runtime.config.values import show_value, toml_value


class ConfigError(UserError):
    """The config cannot be used. ``problems`` holds the lines of the message, one per problem."""

    def __init__(self, problems: list[str]):
        super().__init__("\n".join(problems))
        self.problems = problems


def parse_config(text: str, source: str) -> GalleryConfig:
    """The config in ``text``; ``source`` names it in messages (a path, or "<demo>")."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        where = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        what = re.sub(r"\s*\(at [^)]*\)$", "", str(exc))
        at = f"{source}:{where[1]}:{where[2]}: " if where else f"{source}: at the end of the file: "
        raise ConfigError([f"{at}TOML syntax error: {what}; fix the syntax (strings "
                           "need quotes, e.g. source = \"v4l2:0\")"]) from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise ConfigError([f"{source}: arrays or tables nested too deeply to read; no key of a "
                           "gallery config nests more than two levels"]) from None
    try:
        return GalleryConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError([f"{source}: {line}" for error in exc.errors()
                           for line in _describe(error)]) from None


def load_config(path: str | os.PathLike) -> GalleryConfig:
    try:
        text = read_bounded(path)
    except FileNotFoundError:
        raise ConfigError([f"{path}: no such file; give the path of a gallery config (the "
                           "repository's gallery.toml is a commented example)"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError([f"{path}: cannot be read ({exc}); check the path and that it is a "
                           "UTF-8 text file readable by this user"]) from None
    config = parse_config(text, str(path))
    config._path = str(path)
    return config


def default_config() -> GalleryConfig:
    """Every default: what ``installation demo`` starts from."""
    return GalleryConfig()


_EXPECTED = {"finite_number": "a finite number", "int_type": "an integer",
             "int_from_float": "a whole number", "int_parsing": "an integer",
             "float_type": "a number", "float_parsing": "a number", "string_type": "a string",
             "bool_type": "true or false", "bool_parsing": "true or false", "list_type": "a list",
             "tuple_type": "a list", "model_type": "a table", "model_attributes_type": "a table",
             "dict_type": "a table", "path_type": "a path (a string)"}
_BOUNDS = {"greater_than": ("gt", "greater than"), "greater_than_equal": ("ge", "at least"),
           "less_than": ("lt", "less than"), "less_than_equal": ("le", "at most")}


def _describe(error: dict) -> list[str]:
    """One pydantic error as message lines ``dotted.key: what is wrong; what to do``."""
    loc, kind, value, ctx = error["loc"], error["type"], error.get("input"), error.get("ctx") or {}
    key = _dotted(loc)
    if kind == "keyed":
        return [f"{_dotted((*loc, ctx['key']))}: {ctx['message']}"]
    if kind == "mapping":
        return [f"{_dotted((*loc, sub) if sub else loc)}: {text}" for sub, text in ctx["problems"]]
    if kind == "extra_forbidden":
        model = _model_at(loc[:-1])
        known = ", ".join(model.model_fields) if model else ""
        if len(loc) == 1:
            return [f"[{key}]: unknown section; remove it or fix its spelling (sections: {known})"]
        return [f"{key}: unknown key; remove it or fix its spelling (keys here: {known})"]
    if kind == "missing" and isinstance(loc[-1], int):  # a list of fixed length, too short
        return [f"{_dotted(loc[:-1])}: has too few items{_example(loc)}"]
    if kind == "missing":
        return [f"{key}: is required here; add it"]
    example = _example(loc)
    if kind in _EXPECTED:
        return [f"{key}: must be {_EXPECTED[kind]}, not {show_value(value)}{example}"]
    if kind in _BOUNDS:
        bound, words = _BOUNDS[kind]
        return [f"{key}: must be {words} {ctx[bound]}, not {show_value(value)}{example}"]
    if kind == "literal_error":
        return [f"{key}: must be one of {ctx['expected'].replace(chr(39), chr(34))}, "
                f"not {show_value(value)}"]
    if kind == "too_short" and isinstance(value, str):
        return [f"{key}: must not be empty{example}"]
    if kind == "too_long":
        return [f"{key}: has too many items{example}"]
    if kind == "value_error":
        return [f"{key}: {ctx['error']}"]
    return [f"{key}: {error['msg']}{example}"]


def _dotted(loc: tuple) -> str:
    return "".join(f"[{part}]" if isinstance(part, int) else f".{part}" for part in loc).lstrip(".")


def _model_at(loc: tuple) -> type[BaseModel] | None:
    """The section model at ``loc`` (list indices pass through to the item model)."""
    model: type[BaseModel] | None = GalleryConfig
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part) if model else None
        if field is None:
            return None
        kinds = [field.annotation, *get_args(field.annotation)]
        model = next((k for k in kinds if isinstance(k, type) and issubclass(k, BaseModel)), None)
    return model


def _example(loc: tuple) -> str:
    """``; write e.g. name = DEFAULT`` for the key at ``loc``, where it has a plain default."""
    names = [part for part in loc if isinstance(part, str)]
    model = _model_at(tuple(names[:-1]))
    field = model.model_fields.get(names[-1]) if model and names else None
    if field is None or field.default_factory is not None or field.default is None:
        return ""
    default = field.default
    if not isinstance(default, (bool, int, float, str, tuple, Path)):
        return ""
    return f"; write e.g. {names[-1]} = {toml_value(default)}"
