"""Which cameras are attached, answered in about a second even when there are none."""
from __future__ import annotations

import concurrent.futures
from dataclasses import dataclass

from capture.v4l2 import list_v4l2_devices


@dataclass(frozen=True)
class DeviceEntry:
    spec: str  # what to pass as --source
    name: str
    detail: str


def list_devices(oak_timeout: float = 3.0) -> tuple[list[DeviceEntry], list[str]]:
    """(devices, notes). The OAK search runs in a thread with a hard limit, so a misbehaving
    USB stack cannot hang the command; a note says when a backend could not be asked."""
    devices = [DeviceEntry(f"v4l2:{d.path}", d.name, "capture node" if d.index == 0
                           else f"node {d.index} (usually metadata, not pictures)")
               for d in list_v4l2_devices()]
    notes = []
    pool = concurrent.futures.ThreadPoolExecutor(1)
    future = pool.submit(_oak_devices)
    try:
        devices += future.result(timeout=oak_timeout)
    except ImportError:
        notes.append("OAK: depthai is not installed (pip install depthai)")
    except concurrent.futures.TimeoutError:
        notes.append(f"OAK: the depthai search did not answer within {oak_timeout:g} s")
    except RuntimeError as exc:
        notes.append(f"OAK: depthai search failed ({exc})")
    pool.shutdown(wait=False)
    return devices, notes


def _oak_devices() -> list[DeviceEntry]:
    from capture.oak import list_oak_devices  # depthai is optional; imported only here
    return [DeviceEntry(f"depthai:{device_id}", name or "OAK", state)
            for device_id, name, state in list_oak_devices()]
