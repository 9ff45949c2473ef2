"""Names for the HID usages a game controller uses (HID Usage Tables 1.4, the few pages we need).

We carry our own small table instead of a full HUT so that field names are stable and short:
``'X'``, ``'Rz'``, ``'Hat switch'``, ``'Button 3'``. A usage we have no name for gets a name
built from its numbers (``'Vendor 0xff00:0x0020'``), so every field still has a name and the
mapping config can refer to it.
"""
from __future__ import annotations

import re

GENERIC_DESKTOP = 0x01
SIMULATION = 0x02
BUTTON = 0x09

JOYSTICK = 0x04
GAME_PAD = 0x05
#: (usage page, usage) of the top-level collections that are game controllers.
GAME_CONTROLLER_USAGES = ((GENERIC_DESKTOP, JOYSTICK), (GENERIC_DESKTOP, GAME_PAD))

PAGE_NAMES = {
    0x01: "Generic Desktop",
    0x02: "Simulation Controls",
    0x05: "Game Controls",
    0x06: "Generic Device Controls",
    0x07: "Keyboard",
    0x08: "LED",
    0x09: "Button",
    0x0C: "Consumer",
}

_GENERIC_DESKTOP = {
    0x01: "Pointer", 0x02: "Mouse", 0x04: "Joystick", 0x05: "Game Pad", 0x06: "Keyboard",
    0x07: "Keypad", 0x08: "Multi-axis Controller",
    0x30: "X", 0x31: "Y", 0x32: "Z", 0x33: "Rx", 0x34: "Ry", 0x35: "Rz",
    0x36: "Slider", 0x37: "Dial", 0x38: "Wheel", 0x39: "Hat switch",
    0x3D: "Start", 0x3E: "Select",
    0x40: "Vx", 0x41: "Vy", 0x42: "Vz", 0x43: "Vbrx", 0x44: "Vbry", 0x45: "Vbrz",
    0x85: "System Main Menu",
    0x90: "D-pad Up", 0x91: "D-pad Down", 0x92: "D-pad Right", 0x93: "D-pad Left",
}

_SIMULATION = {
    0xB0: "Aileron", 0xB8: "Elevator", 0xBA: "Rudder", 0xBB: "Throttle",
    0xC4: "Accelerator", 0xC5: "Brake", 0xC8: "Steering",
}

#: Generic Desktop usages that are absolute axes (X .. Wheel) and the hat switch.
AXIS_USAGES = frozenset(range(0x30, 0x39))
HAT_SWITCH = 0x39
DPAD_USAGES = frozenset(range(0x90, 0x94))


def page_name(page: int) -> str:
    if page in PAGE_NAMES:
        return PAGE_NAMES[page]
    if page >= 0xFF00:
        return f"Vendor 0x{page:04x}"
    return f"Page 0x{page:04x}"


def usage_name(page: int, usage_id: int) -> str:
    """The name of one usage, e.g. ``usage_name(1, 0x30) == 'X'``,
    ``usage_name(9, 3) == 'Button 3'``."""
    if page == BUTTON:
        return f"Button {usage_id}"
    if page == GENERIC_DESKTOP and usage_id in _GENERIC_DESKTOP:
        return _GENERIC_DESKTOP[usage_id]
    if page == SIMULATION and usage_id in _SIMULATION:
        return _SIMULATION[usage_id]
    if page >= 0xFF00:
        return f"Vendor 0x{page:04x}:0x{usage_id:04x}"
    return f"{page_name(page)} 0x{usage_id:04x}"


def full_usage_name(usage: int) -> str:
    """Name of a 32-bit usage (page in the high 16 bits)."""
    return usage_name(usage >> 16, usage & 0xFFFF)


_NAMED = frozenset(_GENERIC_DESKTOP.values()) | frozenset(_SIMULATION.values())
_NUMBERED = re.compile(r"(Button [1-9]\d{0,4}|Vendor 0x[0-9a-f]{4}:0x[0-9a-f]{4}|"
                       r"(%s|Page 0x[0-9a-f]{4}) 0x[0-9a-f]{4})(#[2-9]\d*)?"
                       % "|".join(re.escape(n) for n in PAGE_NAMES.values()))


def is_usage_name(name: str) -> bool:
    """Whether some field of some controller can have this name (what :func:`usage_name` makes,
    with the ``#2`` of a repeated one): a mapping that names anything else never fires."""
    base = re.sub(r"#[2-9]\d*$", "", name)
    return base in _NAMED or _NUMBERED.fullmatch(name) is not None
