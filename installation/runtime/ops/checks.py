"""What the machine has: the devices, files and monitor a valid config names.

Separate from parsing (:mod:`installation.runtime.config`) because it looks at the machine: a
config can be valid and still name a camera that is unplugged today.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from capture.registry import source_problem
from installation.controllers.device_spec import (
    ControllerSpecError,
    controller_problem,
    parse_controller_spec,
)
from installation.errors import UserError
from installation.regions.mask_files import check_region_file
from installation.runtime.config import GalleryConfig, toml_value


@dataclass(frozen=True)
class Problem:
    """What is wrong with one config key on this machine. ``fatal=False``: a device that may be
    plugged in later (a camera, a controller), with which the installation starts anyway."""

    key: str  # the dotted config key, e.g. "camera.source"
    message: str  # what is wrong; what to do
    fatal: bool = True

    def __str__(self) -> str:
        return f"{self.key}: {self.message}"

def check_devices(config: GalleryConfig) -> list[Problem]:
    """Problems with the devices and files ``config`` names (``str(problem)`` reads
    ``dotted.key: what; what to do``).

    Fast (no camera is opened; the monitor query runs in a short-lived subprocess so that
    glfw's state in this process is untouched and a hung X server cannot hang us). An empty list
    means everything named is there; devices can still vanish later, which the runtime handles.
    """
    camera = source_problem(config.camera.source)
    problems = [Problem("camera.source", camera, fatal=False)] if camera else []
    try:
        controller = controller_problem(parse_controller_spec(config.controller.device))
    except ControllerSpecError:  # a --controller override: opening it says what is wrong
        controller = None
    if controller:
        problems.append(Problem("controller.device", controller, fatal=False))
    region_file = config.texture.region_file
    if region_file and not region_file.is_file():
        problems.append(Problem("texture.regions", f"no region file at {region_file}; fix the "
                                "path, or use \"auto\" (regions from motion) or \"none\""))
    elif region_file:
        try:
            check_region_file(region_file)
        except UserError as exc:
            problems.append(Problem("texture.regions", str(exc)))
    still = config.schedule.closed_image
    if still and not still.is_file():
        problems.append(Problem("schedule.closed", f"no image at {still}; fix the path or use "
                                "\"black\""))
    for key, folder in (("library.store", config.library.store),
                        ("logging.path", config.logging.path.parent)):
        problems += _writable(key, folder)
    if config.display.output in ("video", "png"):
        folder = (config.display.path if config.display.output == "png"
                  else config.display.path.parent)
        problems += _writable("display.path", folder)
    if config.display.output == "window":
        problems += _display_problems(config.display.monitor)
    return problems


def _writable(key: str, folder: Path) -> list[Problem]:
    """A folder that exists and is writable, or can be created by this user. Permissions alone
    do not tell (root may write anywhere by them, yet not under /proc or a read-only mount):
    the folder is made and a file written in it, as the runtime will."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as exc:
        return [Problem(key, f"{folder} cannot be written or created by this user "
                        f"({exc.strerror or exc}); pick another folder or fix the permissions")]
    return []


_MONITOR_QUERY = """
import json, glfw
glfw.ERROR_REPORTING = "ignore"
if not glfw.init():
    print(json.dumps({"error": str(glfw.get_error()[1])}))
else:
    print(json.dumps({"monitors": [glfw.get_monitor_name(m).decode(errors="replace")
                                   for m in glfw.get_monitors() or []]}))
    glfw.terminate()
"""


def _display_problems(monitor: int | str | None) -> list[Problem]:
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if not display:
        return [Problem("display.output", "\"window\" needs a display and none is available "
                        "(DISPLAY is not set); set output = \"headless\" (or \"video\"), or set "
                        "DISPLAY (e.g. Environment=DISPLAY=:0 in the systemd unit)")]
    try:
        run = subprocess.run([sys.executable, "-c", _MONITOR_QUERY], capture_output=True,
                             text=True, timeout=10)
        answer = json.loads(run.stdout.strip().splitlines()[-1])
    except (subprocess.TimeoutExpired, IndexError, json.JSONDecodeError):
        answer = {"error": "the monitor query did not answer"}
    if "error" in answer:
        return [Problem("display.output", f"the display {display} cannot be used "
                        f"({answer['error']}); check that the X session runs and this user may "
                        "use it, or set output = \"headless\"")]
    names = answer["monitors"]
    if not names:
        return [Problem("display.output", f"no monitor is connected to display {display}; "
                        "connect one or set output = \"headless\"")]
    found = (0 <= monitor < len(names) if isinstance(monitor, int)
             else monitor is None or any(monitor.lower() in n.lower() for n in names))
    if not found:
        connected = ", ".join(f"{i} = {toml_value(n)}" for i, n in enumerate(names))
        return [Problem("display.monitor", f"no connected monitor matches {toml_value(monitor)} "
                        f"(connected: {connected}); set monitor to one of these indices or "
                        "names")]
    return []
