"""The gallery config: one TOML file, checked completely before anything starts.

A technician edits this file on site, often over ssh, and reads the answer on a terminal. So
every problem comes back at once, one per line, as ``FILE: dotted.key: what is wrong; what to
do``, never as a pydantic dump or a traceback (:class:`ConfigError`). Every section and key is
optional (the defaults are the embedded demo's), and an unknown key is an error, so a typo
cannot silently leave a default in force.

Relative paths are taken relative to the working directory, as on the command line (the systemd
unit sets ``WorkingDirectory``); ``~`` is expanded. :func:`check_devices` is separate from
parsing (it lives in :mod:`installation.runtime.checks`) because it looks at the machine
(cameras, files, monitors): a config can be valid and still name a camera unplugged today.
"""
from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import re
import tomllib
import zoneinfo
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

from pydantic import (AfterValidator, BaseModel, ConfigDict, Field, Strict, ValidationError,
                      field_validator, model_validator)
from pydantic_core import PydanticCustomError

from capture.errors import UnknownBackend
from capture.library import default_store
from capture.registry import parse_spec
from installation.controllers.device_spec import ControllerSpecError, parse_controller_spec
from installation.controllers.mapping import ControlMapping
from installation.errors import UserError
from installation.regions.region import MAX_FEATHER_PX
from installation.texture.analysis import TextureParams
from installation.texture.settings import SETTINGS


class ConfigError(UserError):
    """The config cannot be used. ``problems`` holds the lines of the message, one per problem."""

    def __init__(self, problems: list[str]):
        super().__init__("\n".join(problems))
        self.problems = problems


MAX_SIDE = 8192  # pixels of a picture side: 8K fits; more is a typo (and gigabytes of frame)

FilePath = Annotated[Path, Strict(False), AfterValidator(lambda p: p.expanduser())]


class Section(BaseModel):
    # allow_inf_nan=False: a NaN passes every bound (all comparisons are false) and an infinity
    # passes every lower bound; neither is a setting anyone means
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True,
                              arbitrary_types_allowed=True, allow_inf_nan=False)


class CameraSection(Section):
    source: str = "v4l2:0"  # a capture spec: v4l2:0, v4l2:/dev/video2, depthai, replay:PATH
    width: int = Field(1280, gt=0, le=MAX_SIDE)
    height: int = Field(720, gt=0, le=MAX_SIDE)
    fps: float = Field(30.0, gt=0, le=1000)
    # record each frame's depth with the clip (an OAK's stereo depth, or a replayed clip's own),
    # for depth mattes and the 3D portrait; costs disk and CPU, so off unless asked for
    depth: bool = False

    @field_validator("source")
    @classmethod
    def _spec(cls, value: str) -> str:
        try:
            parse_spec(value)
        except UnknownBackend as exc:
            raise ValueError(f"{exc}; set source to one of them")
        return value

    @model_validator(mode="after")
    def _depth_source(self) -> "CameraSection":
        if self.depth and parse_spec(self.source)[0] == "v4l2":
            raise _keyed("depth", "a V4L2 camera measures no depth; set source to depthai (an "
                                  "OAK camera) or depth = false")
        return self


class LibrarySection(Section):
    store: FilePath = Field(default_factory=lambda: Path(default_store()))
    max_clips: int = Field(50, ge=1)
    max_bytes: Annotated[int, Field(gt=0)] = 20_000_000_000

    @field_validator("max_bytes", mode="before")
    @classmethod
    def _whole_float(cls, value: Any) -> Any:
        # 20e9 reads better than 20_000_000_000, and TOML makes it a float
        return int(value) if isinstance(value, float) and value.is_integer() else value


class RecordingSection(Section):
    seconds: float = Field(10.0, ge=1, le=120)
    trigger: Literal["button", "motion", "both"] = "button"
    motion_threshold: float = Field(0.02, gt=0, lt=1)  # fraction of pixels that change
    cooldown_seconds: float = Field(20.0, ge=0)


def _setting(name: str):
    """A [texture] field of the method's setting ``name``: its default and bounds."""
    return Field(getattr(TextureParams(), name), **SETTINGS[name].pydantic())


class TextureSection(Section):
    # the method's settings: defaults and bounds are the core's own (texture/settings.py)
    taps: int = _setting("taps")
    alpha: float = _setting("alpha")
    p: float = _setting("p")
    sigma_multiple: float = _setting("sigma_multiple")
    jump_rate: float = _setting("jump_rate")  # mean jumps per second; 0: sigma_multiple
    min_gap: int = _setting("min_gap")
    feature_width: int = _setting("feature_width")
    crossfade: int = Field(3, ge=0)  # frames blended around each jump
    transition: Literal["crossfade", "morph"] = "crossfade"
    regions: str = Field("none", min_length=1)  # "none", "auto" or a region file
    background: Literal["still", "texture"] = "still"
    feather: float = Field(6.0, ge=0, le=MAX_FEATHER_PX)  # pixels of soft edge around each region
    steer_region: int | None = Field(None, ge=0)  # the region the controller steers; None: all

    @property
    def region_file(self) -> Path | None:
        return None if self.regions in ("none", "auto") else Path(self.regions).expanduser()


class DisplaySection(Section):
    output: Literal["window", "headless", "video", "png"] = "window"
    fullscreen: bool = True
    monitor: int | str | None = None  # glfw index (0 is the primary) or part of its name
    size: Annotated[tuple[Annotated[int, Field(gt=0, le=MAX_SIDE)],
                          Annotated[int, Field(gt=0, le=MAX_SIDE)]], Strict(False)] = (1920, 1080)
    fit: Literal["letterbox", "crop"] = "letterbox"
    path: FilePath = Path("out/installation.avi")  # for output = "video" (a file) or "png" (a folder)
    fps: float | None = Field(None, gt=0)  # None: the clip's own rate
    # a clip recorded with depth plays as the 3D video portrait (a surface the stick looks
    # around); clips without depth play flat either way. Off: every clip flat
    portrait: bool = False

    @field_validator("monitor", mode="before")
    @classmethod
    def _monitor(cls, value: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, str)):
            raise ValueError(f"must be a monitor index (0 is the primary) or part of its name, not "
                             f"{_show(value)}; list them with `xrandr --listmonitors`")
        return value

    @model_validator(mode="after")
    def _video_suffix(self) -> "DisplaySection":
        from render.outputs import FOURCC_BY_SUFFIX  # render loads GL modules: only when needed
        if self.output == "video" and self.path.suffix.lower() not in FOURCC_BY_SUFFIX:
            raise _keyed("path", f"a video file must end in {', '.join(FOURCC_BY_SUFFIX)}, not "
                                 f"{toml_value(str(self.path))}; rename it")
        return self


class TargetRange(Section):
    """One target of range control: a named span of each clip, in seconds from its start."""
    name: str = Field(min_length=1)
    start: float = Field(ge=0)
    end: float = Field(gt=0)

    @model_validator(mode="after")
    def _ordered(self) -> "TargetRange":
        if self.end <= self.start:
            raise ValueError(f"range {self.name!r} ends ({self.end} s) before it starts "
                             f"({self.start} s); give start < end")
        return self


class ControllerSection(Section):
    device: str = "auto"  # auto | none | hidraw:/dev/hidrawN | replay:FILE
    mapping: ControlMapping = Field(default_factory=ControlMapping)
    range_count: int = Field(4, ge=1, le=16)  # range control: even parts of each clip...
    ranges: list[TargetRange] = []  # ...or these spans, left to right on the stick

    @field_validator("device")
    @classmethod
    def _device(cls, value: str) -> str:
        try:
            parse_controller_spec(value, strict=True)
        except ControllerSpecError:
            raise ValueError(f"unknown controller {toml_value(value)}; use \"auto\", \"none\", "
                             "\"hidraw:/dev/hidrawN\" or \"replay:FILE\"") from None
        return value

    @field_validator("mapping", mode="before")
    @classmethod
    def _mapping(cls, value: Any) -> ControlMapping:
        if not isinstance(value, dict):
            raise ValueError(f"must be a table ([controller.mapping]), not {_show(value)}")
        # from_dict says what is wrong but not always where: check the keys one at a time first
        problems = [(key, problem) for key, item in value.items()
                    if (problem := _mapping_problem(key, item))]
        if not problems:
            try:
                return ControlMapping.from_dict(value)
            except (ValueError, TypeError) as exc:
                problems = [("", f"{exc}; see [controller.mapping] in the example gallery.toml")]
        raise PydanticCustomError("mapping", "{problems}", {"problems": problems})


def _mapping_problem(key: str, item: Any) -> str | None:
    """What is wrong with one [controller.mapping] key on its own, or None."""
    fields = ControlMapping.__dataclass_fields__
    if key not in fields:
        return f"unknown key; remove it or fix its spelling (keys here: {', '.join(fields)})"
    default = getattr(ControlMapping(), key)
    names = ((isinstance(item, str) and key != "stick")  # "XY" must not pass as two axes
             or (isinstance(item, list) and all(isinstance(n, str) for n in item)))
    expected = ("true or false" if isinstance(default, bool) and not isinstance(item, bool) else
                "a number" if isinstance(default, float) and (isinstance(item, bool) or
                                                              not isinstance(item, (int, float))) else
                "a string" if isinstance(default, str) and not isinstance(item, str) else
                "a name or a list of names" if isinstance(default, tuple) and not names else
                "a table of action = names" if key == "buttons" and not isinstance(item, dict) else None)
    if expected:
        return f"must be {expected}, not {_show(item)}; write e.g. {key} = {toml_value(default)}"
    try:
        ControlMapping.from_dict({key: item})
    except (ValueError, TypeError) as exc:
        return f"{exc}; see [controller.mapping] in the example gallery.toml"
    return None


class AttractSection(Section):
    clip_seconds: float = Field(60.0, gt=0)
    crossfade_seconds: float = Field(2.0, ge=0)
    idle_seconds: float = Field(30.0, gt=0)  # no controller input this long: nobody is there

    @model_validator(mode="after")
    def _fade_fits(self) -> "AttractSection":
        if self.crossfade_seconds >= self.clip_seconds:
            raise _keyed("crossfade_seconds", "must be shorter than attract.clip_seconds "
                         f"({self.clip_seconds:g}); shorten the crossfade")
        return self


DAYS = ("mon", "tue", "wed", "thu", "fri", "sat", "sun")


def parse_days(text: str) -> tuple[int, ...]:
    """``"mon-fri"``, ``"sat,sun"``, ``"daily"``, ``"fri-mon"`` (wraps) -> weekdays, 0 = Monday."""
    if text.strip().lower() == "daily":
        return tuple(range(7))
    days: set[int] = set()
    for part in text.lower().split(","):
        ends = [e.strip()[:3] for e in part.split("-")]
        if len(ends) > 2 or any(e not in DAYS for e in ends):
            raise ValueError(f"cannot read {toml_value(text)} as days; write e.g. \"mon-fri\", "
                             "\"sat,sun\" or \"daily\"")
        first, last = DAYS.index(ends[0]), DAYS.index(ends[-1])
        days.update((first + k) % 7 for k in range((last - first) % 7 + 1))
    return tuple(sorted(days))


def _clock_time(value: Any) -> dt.time:
    if isinstance(value, dt.time):  # a TOML local time, 10:00:00
        return value
    if isinstance(value, str) and re.fullmatch(r"\d{1,2}:\d{2}", value):
        hours, minutes = map(int, value.split(":"))
        if hours < 24 and minutes < 60:
            return dt.time(hours, minutes)
    raise ValueError(f"must be a time of day like \"10:00\" (24-hour clock), not {_show(value)}")


class Hours(Section):
    days: tuple[int, ...]  # weekdays, 0 = Monday (written "mon-fri", "sat,sun", "daily")
    open: dt.time
    close: dt.time  # at or before ``open``: closes the next day (open 20:00, close 02:00)

    @field_validator("days", mode="before")
    @classmethod
    def _days(cls, value: Any) -> Any:
        if not isinstance(value, str):
            raise ValueError(f"must be a string like \"mon-fri\", not {_show(value)}")
        return parse_days(value)

    @field_validator("open", "close", mode="before")
    @classmethod
    def _times(cls, value: Any) -> dt.time:
        return _clock_time(value)

    @model_validator(mode="after")
    def _not_empty(self) -> "Hours":
        if self.open == self.close:
            raise _keyed("close", "equals open; for a 24-hour day write open = \"00:00\" and "
                         "close = \"23:59\", or leave hours out (always open)")
        return self


class ScheduleSection(Section):
    hours: list[Hours] = []  # empty: always open
    closed: str = Field("black", min_length=1)  # "black" or a still image shown while closed
    timezone: str | None = None  # IANA name, e.g. "Europe/Berlin"; None: the machine's local time

    @field_validator("timezone")
    @classmethod
    def _zone(cls, value: str | None) -> str | None:
        if value is not None:
            try:
                zoneinfo.ZoneInfo(value)
            except (zoneinfo.ZoneInfoNotFoundError, ValueError):
                raise ValueError(f"unknown time zone {toml_value(value)}; use an IANA name like "
                                 "\"Europe/Berlin\" (see `timedatectl list-timezones`)")
        return value

    @property
    def closed_image(self) -> Path | None:
        return None if self.closed == "black" else Path(self.closed).expanduser()

    @property
    def zone(self) -> zoneinfo.ZoneInfo | None:
        return zoneinfo.ZoneInfo(self.timezone) if self.timezone else None


def parse_listen(text: str) -> tuple[str, int]:
    """``"127.0.0.1:8321"``, ``"[::1]:8321"``, ``"0.0.0.0:0"`` -> (host, port)."""
    match = re.fullmatch(r"\[([0-9a-fA-F:.]+)\]:(\d+)|([^:\[\]]*):(\d+)", text)
    if not match or int(match[2] or match[4]) > 65535:
        raise ValueError(f"{toml_value(text)} is not HOST:PORT; write e.g. \"127.0.0.1:8321\"")
    return (match[1] or match[3]), int(match[2] or match[4])


def is_loopback(host: str) -> bool:
    """Only this machine can reach ``host``. A name other than localhost counts as public."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class StatusSection(Section):
    listen: str = "127.0.0.1:8321"
    token: str | None = None  # required when listen is not a loopback address

    @field_validator("listen")
    @classmethod
    def _listen(cls, value: str) -> str:
        parse_listen(value)
        return value

    @field_validator("token")
    @classmethod
    def _token(cls, value: str | None) -> str | None:
        if value is not None and (len(value) < 16 or re.search(r"\s", value)):
            raise ValueError("must be at least 16 characters without spaces; make one with "
                             "`python -c 'import secrets; print(secrets.token_urlsafe())'`")
        return value

    @model_validator(mode="after")
    def _token_off_loopback(self) -> "StatusSection":
        if self.token is None and not is_loopback(self.host):
            raise _keyed("token", f"is required because listen = {toml_value(self.listen)} is reachable "
                         "from other machines; set a token (`python -c 'import secrets; "
                         "print(secrets.token_urlsafe())'`) or listen on 127.0.0.1")
        return self

    @property
    def host(self) -> str:
        return parse_listen(self.listen)[0]

    @property
    def port(self) -> int:
        return parse_listen(self.listen)[1]


class OscSection(Section):
    """OSC in (off unless ``listen`` is set; off loopback only from ``allow``) and out."""

    listen: str | None = None  # e.g. "127.0.0.1:9000"
    allow: list[str] = []  # addresses, besides this machine, that may send
    send: list[str] = []  # "HOST:PORT" targets of /vt/clip, /vt/jump, /vt/recording, /vt/visitor

    @field_validator("listen")
    @classmethod
    def _listen(cls, value: str | None) -> str | None:
        if value is not None:
            parse_listen(value)
        return value

    @field_validator("allow")
    @classmethod
    def _allow(cls, value: list[str]) -> list[str]:
        for item in value:
            try:
                ipaddress.ip_address(item)
            except ValueError:
                raise ValueError(f"{toml_value(item)} is not an IP address; list addresses, "
                                 "e.g. allow = [\"192.168.1.20\"]") from None
        return value

    @field_validator("send")
    @classmethod
    def _send(cls, value: list[str]) -> list[str]:
        for item in value:
            if parse_listen(item)[1] == 0:
                raise ValueError(f"{toml_value(item)}: port 0 is nowhere to send to; give the "
                                 "receiver's port, e.g. \"127.0.0.1:9001\"")
        return value

    @model_validator(mode="after")
    def _allow_off_loopback(self) -> "OscSection":
        off_loopback = self.listen is not None and not is_loopback(parse_listen(self.listen)[0])
        if off_loopback and not self.allow:
            raise _keyed("allow", f"is required because listen = {toml_value(self.listen)} is "
                         "reachable from other machines; list the addresses that may send "
                         "(allow = [\"192.168.1.20\"]) or listen on 127.0.0.1")
        return self


class LoggingSection(Section):
    path: FilePath = Path("logs/installation.log")
    max_bytes: int = Field(10_000_000, ge=4096)
    backups: int = Field(5, ge=1)  # 0 would make the file grow without bound
    level: Literal["debug", "info", "warning", "error", "critical"] = "info"


class SupervisionSection(Section):
    heartbeat_seconds: float = Field(5.0, gt=0)  # a part silent this long counts as stalled
    restart_backoff_max: float = Field(30.0, gt=0)  # longest wait between restarts of a part


class SpritesSection(Section):
    # a visitor's clip also becomes a video sprite swimming over the picture; off by default:
    # its analysis (matte, distances, tables) costs seconds of CPU per recording
    enabled: bool = False
    capacity: int = Field(6, ge=1, le=32)  # sprites in the pond; beyond it the oldest leaves
    matte: Literal["auto", "background", "depth"] = "auto"  # auto: depth when the clip has it
    mirror: bool = True  # every frame flipped too: twice the repertoire, no memory more
    directions: int = Field(16, ge=4, le=64)  # steering tables per pace


class GalleryConfig(Section):
    camera: CameraSection = Field(default_factory=CameraSection)
    library: LibrarySection = Field(default_factory=LibrarySection)
    recording: RecordingSection = Field(default_factory=RecordingSection)
    texture: TextureSection = Field(default_factory=TextureSection)
    display: DisplaySection = Field(default_factory=DisplaySection)
    controller: ControllerSection = Field(default_factory=ControllerSection)
    attract: AttractSection = Field(default_factory=AttractSection)
    schedule: ScheduleSection = Field(default_factory=ScheduleSection)
    status: StatusSection = Field(default_factory=StatusSection)
    osc: OscSection = Field(default_factory=OscSection)
    logging: LoggingSection = Field(default_factory=LoggingSection)
    supervision: SupervisionSection = Field(default_factory=SupervisionSection)
    sprites: SpritesSection = Field(default_factory=SpritesSection)

    def texture_params(self) -> TextureParams:
        return TextureParams().with_settings(self.texture.model_dump())


# --- loading and the messages -------------------------------------------------------------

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
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError([f"{path}: no such file; give the path of a gallery config (the "
                           "repository's gallery.toml is a commented example)"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError([f"{path}: cannot be read ({exc}); check the path and that it is a "
                           "UTF-8 text file readable by this user"]) from None
    return parse_config(text, str(path))


def default_config() -> GalleryConfig:
    """Every default: what ``installation demo`` starts from."""
    return GalleryConfig()


def _keyed(key: str, message: str) -> PydanticCustomError:
    """An error a section validator raises about one of its keys (pydantic would name the section)."""
    return PydanticCustomError("keyed", "{message}", {"key": key, "message": message})


_EXPECTED = {"finite_number": "a finite number", "int_type": "an integer", "int_from_float": "a whole number", "int_parsing": "an integer",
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
        return [f"{key}: must be {_EXPECTED[kind]}, not {_show(value)}{example}"]
    if kind in _BOUNDS:
        bound, words = _BOUNDS[kind]
        return [f"{key}: must be {words} {ctx[bound]}, not {_show(value)}{example}"]
    if kind == "literal_error":
        return [f"{key}: must be one of {ctx['expected'].replace(chr(39), chr(34))}, "
                f"not {_show(value)}"]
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


def _show(value: Any) -> str:
    """A value as the user wrote it, with its TOML type: ``"yes" (a string)``."""
    kind = ("a boolean" if isinstance(value, bool) else "an integer" if isinstance(value, int)
            else "a number" if isinstance(value, float) else "a string" if isinstance(value, str)
            else "a list" if isinstance(value, list) else "a table" if isinstance(value, dict)
            else type(value).__name__)
    return f"{toml_value(value)} ({kind})"
