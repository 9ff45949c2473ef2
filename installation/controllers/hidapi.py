"""Finding and opening game controllers with hidapi.

A *source* has two methods, ``enumerate() -> list[DeviceInfo]`` and ``open(info) -> device``,
where the device is a hidapi ``device`` object (``read``, ``set_nonblocking``,
``get_report_descriptor``, ``close``). Everything above this module talks only to that device
interface, which is what lets a report player (``recording.ReportPlayer``) stand in for the
hardware at the lowest level, and replay go through the same decoding path.

Backend: ``import hidraw`` (the /dev/hidraw backend of the hidapi wheel, Linux) is preferred
for gamepads; ``import hid`` (libusb) is the fallback. A controller is a top-level collection
with usage page 1 and usage 4 (joystick) or 5 (game pad). The hidraw backend may report usage
page 0 for a device; then we open it and read its report descriptor to decide.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any, Protocol

from capture.errors import BackendNotInstalled
from installation.controllers import usages as U
from installation.controllers.parser import parse_descriptor

log = logging.getLogger(__name__)


class Device(Protocol):
    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]: ...
    def set_nonblocking(self, v: bool) -> Any: ...
    def get_report_descriptor(self, max_length: int = 4096) -> list[int]: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class DeviceInfo:
    path: bytes
    vendor_id: int = 0
    product_id: int = 0
    product: str = ""
    manufacturer: str = ""
    serial: str = ""
    usage_page: int = 0
    usage: int = 0
    interface_number: int = -1
    note: str = ""               # e.g. why the usage could not be determined

    @property
    def path_str(self) -> str:
        if isinstance(self.path, bytes):
            return self.path.decode(errors="replace")
        return str(self.path)

    @property
    def is_game_controller(self) -> bool:
        return (self.usage_page, self.usage) in U.GAME_CONTROLLER_USAGES

    @property
    def usage_str(self) -> str:
        if not self.usage_page:
            return "unknown"
        return (f"{U.usage_name(self.usage_page, self.usage)} "
                f"(0x{self.usage_page:02x}:0x{self.usage:02x})")

    @classmethod
    def from_hidapi(cls, d: dict) -> "DeviceInfo":
        path = d.get("path") or b""
        return cls(
            path=path if isinstance(path, bytes) else str(path).encode(),
            vendor_id=int(d.get("vendor_id") or 0), product_id=int(d.get("product_id") or 0),
            product=d.get("product_string") or "", manufacturer=d.get("manufacturer_string") or "",
            serial=d.get("serial_number") or "",
            usage_page=int(d.get("usage_page") or 0), usage=int(d.get("usage") or 0),
            interface_number=int(d.get("interface_number")
                                 if d.get("interface_number") is not None else -1),
        )


def load_backend(name: str = "auto"):
    """The hidapi module: 'hidraw', 'hid', or 'auto' (hidraw where importable, else hid)."""
    names = ("hidraw", "hid") if name == "auto" else (name,)
    errors = []
    for n in names:
        try:
            module = __import__(n)
        except ImportError as exc:
            errors.append(f"{n}: {exc}")
            continue
        if hasattr(module, "device") and hasattr(module, "enumerate"):
            return module
        errors.append(f"{n}: not the hidapi module")
    raise BackendNotInstalled("no hidapi backend (pip install hidapi): " + "; ".join(errors))


class HidapiSource:
    """Real devices through one hidapi backend module."""

    def __init__(self, backend: Any = None) -> None:
        self.backend = backend if backend is not None else load_backend()

    @property
    def name(self) -> str:
        return getattr(self.backend, "__name__", "hidapi")

    def enumerate(self) -> list[DeviceInfo]:
        return [DeviceInfo.from_hidapi(d) for d in self.backend.enumerate(0, 0)]

    def open(self, info: DeviceInfo) -> Device:
        dev = self.backend.device()
        dev.open_path(info.path)
        return dev


class FallbackSource:
    """hidraw first, then hid (libusb): the libusb backend is asked only when hidraw sees no
    game controller (e.g. /dev/hidraw* not readable by this user, or a kernel without hidraw).
    A device is opened through the backend that listed it."""

    def __init__(self, sources: list[HidapiSource]) -> None:
        self.sources = sources
        self._owner: dict[bytes, HidapiSource] = {}

    @property
    def name(self) -> str:
        return "+".join(s.name for s in self.sources)

    def enumerate(self) -> list[DeviceInfo]:
        listed: list[DeviceInfo] = []
        for source in self.sources:
            try:
                listed = source.enumerate()
            except OSError as exc:
                log.info("controller backend %s cannot list devices: %s", source.name, exc)
                continue
            self._owner.update({info.path: source for info in listed})
            if any(info.is_game_controller or info.usage_page == 0 for info in listed):
                break  # this backend sees something that is (or may be) a controller
        return listed

    def open(self, info: DeviceInfo) -> Device:
        return self._owner.get(info.path, self.sources[0]).open(info)


def auto_source() -> HidapiSource | FallbackSource:
    """The controller source for ``auto``: hidraw with hid (libusb) as fallback where both
    import, else whichever does; :class:`~capture.errors.BackendNotInstalled` when neither
    does."""
    sources = []
    for name in ("hidraw", "hid"):
        try:
            sources.append(HidapiSource(load_backend(name)))
        except BackendNotInstalled:
            continue
    if not sources:
        load_backend("auto")  # raises, naming both failures
    return sources[0] if len(sources) == 1 else FallbackSource(sources)


def probe_usage(source, info: DeviceInfo) -> DeviceInfo:
    """Fill in the usage from the report descriptor (for backends that report usage page 0)."""
    try:
        dev = source.open(info)
    except OSError as exc:
        return replace(info, note=f"cannot open: {exc}")
    try:
        desc = parse_descriptor(bytes(dev.get_report_descriptor()))
    except (OSError, ValueError) as exc:
        return replace(info, note=f"cannot read report descriptor: {exc}")
    finally:
        close_quietly(dev)
    app = desc.controller_application
    return replace(info, usage_page=app >> 16, usage=app & 0xFFFF)


def close_quietly(dev) -> None:
    """Close a device that may have vanished: failing to close it must not matter."""
    try:
        dev.close()
    except Exception:  # noqa: BLE001
        pass


def find_controllers(source=None, *, include_unknown: bool = False,
                     probe_cache: dict | None = None) -> list[DeviceInfo]:
    """Game controllers that ``source`` (default: the hidapi backend) can see, in the order
    the backend lists them, one entry per device path. ``include_unknown`` also returns
    devices whose usage could not be determined (with ``note`` saying why). ``probe_cache``
    (path -> probed info) keeps a periodic re-scan from reopening the same devices."""
    source = source if source is not None else HidapiSource()
    found: list[DeviceInfo] = []
    seen: set[bytes] = set()
    for info in source.enumerate():
        if info.path in seen:
            continue
        if info.usage_page == 0:
            if probe_cache is not None and info.path in probe_cache:
                info = probe_cache[info.path]
            else:
                info = probe_usage(source, info)
                if probe_cache is not None and not info.note:
                    probe_cache[info.path] = info
        if info.is_game_controller or (include_unknown and info.note):
            seen.add(info.path)
            found.append(info)
    return found
