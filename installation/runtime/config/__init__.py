"""The gallery config: one TOML file, checked completely before anything starts.

A technician edits this file on site, often over ssh, and reads the answer on a terminal. So
every problem comes back at once, one per line, as ``FILE: dotted.key: what is wrong; what to
do``, never as a pydantic dump or a traceback (:class:`ConfigError`). Every section and key is
optional (the defaults are the embedded demo's), and an unknown key is an error, so a typo
cannot silently leave a default in force.

Relative paths are taken relative to the working directory, as on the command line (the systemd
unit sets ``WorkingDirectory``); ``~`` is expanded. :func:`check_devices` is separate from
parsing (it lives in :mod:`installation.runtime.ops.checks`) because it looks at the machine
(cameras, files, monitors): a config can be valid and still name a camera unplugged today.

Modules, lowest first: :mod:`.values` (how values are written and shown, the base model),
:mod:`.hours` ([schedule]), :mod:`.network` ([status], [osc], ``HOST:PORT``), :mod:`.sections`
(the rest and :class:`GalleryConfig`), :mod:`.load` (loading and the messages).
"""
from installation.runtime.config.hours import DAYS, Hours, ScheduleSection, parse_days
from installation.runtime.config.load import ConfigError, default_config, load_config, parse_config
from installation.runtime.config.network import OscSection, StatusSection, is_loopback, parse_listen
from installation.runtime.config.sections import (
                                              AttractSection,
                                              CameraSection,
                                              ControllerSection,
                                              DisplaySection,
                                              GalleryConfig,
                                              LibrarySection,
                                              LoggingSection,
                                              RecordingSection,
                                              SpritesSection,
                                              SupervisionSection,
                                              TargetRange,
                                              TextureSection,
)
from installation.runtime.config.values import MAX_SIDE, FilePath, Section, toml_value

__all__ = [
    "AttractSection", "CameraSection", "ConfigError", "ControllerSection", "DAYS",
    "DisplaySection", "FilePath", "GalleryConfig", "Hours", "LibrarySection", "LoggingSection",
    "MAX_SIDE", "OscSection", "RecordingSection", "ScheduleSection", "Section", "SpritesSection",
    "StatusSection", "SupervisionSection", "TargetRange", "TextureSection", "default_config",
    "is_loopback", "load_config", "parse_config", "parse_days", "parse_listen", "toml_value",
]
