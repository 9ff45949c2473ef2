"""A HID report descriptor parser and report decoder of our own.

Why our own: the decoding must follow each controller's own descriptor (so any standard game
controller works without a per-model table), and hid-tools, the reference parser, is GPL; it is
used only in the tests, to check this one field by field.

What it does (HID 1.11, section 6.2.2): it walks the short items (main, global, local; long
items are skipped), keeps the global state with Push/Pop, resolves usages (a 4-byte Usage is an
extended usage that carries its own page; a 1- or 2-byte one takes the current Usage Page, also
when the page is changed after the Usage but before the main item), expands Usage Minimum/Maximum,
and lays out the fields of every report id bit by bit. A numbered report starts with its
one-byte id, so bit offsets count from the first byte that hidapi's ``read()`` returns.
The item walk lives in parser.py (``parse_descriptor``, which builds these classes and so imports
this module, never the other way round); this module holds the field model and the decoder.

Choices where parsers differ (written down so that nobody has to rediscover them):

* A field is signed when its Logical Minimum is negative; a 1-bit field is never sign-extended
  (as hid-tools). Logical and Physical Maximum are sign-extended only when the matching minimum
  is negative (as the Linux kernel); hid-tools never sign-extends the maxima, which differs only
  for odd descriptors such as ``Logical Minimum (-128) Logical Maximum (0xff)``.
* A Variable main item with more Report Count than usages repeats its last usage (kernel and
  hid-tools do the same); such repeated names get a ``#2``, ``#3`` suffix so names stay unique.
* Constant main items are padding: they take bits but yield no field.
* Report ID is a global item, so Push/Pop saves and restores it (as the spec says).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Iterable, Mapping

from installation.controllers import usages as U
from installation.errors import UserError

INPUT, OUTPUT, FEATURE = "input", "output", "feature"
_MAIN_KIND = {0x8: INPUT, 0x9: OUTPUT, 0xB: FEATURE}


class DescriptorError(UserError):
    """The report descriptor cannot be parsed (truncated item, Pop without Push, ...)."""


@dataclass(frozen=True, slots=True)
class Field:
    """One decodable field of a report.

    A Variable main item yields one Field per Report Count element; an Array main item yields
    one Field with ``count`` slots, each holding an index into ``usages`` (+ logical_min).
    """

    name: str
    kind: str                   # 'input', 'output' or 'feature'
    report_id: int | None       # None for a descriptor without report ids
    usage_page: int             # 16-bit page of ``usage``
    usage: int                  # 16-bit usage id
    bit_offset: int             # from the first byte of the report as read (the id byte included)
    bit_size: int               # of one element
    logical_min: int
    logical_max: int
    physical_min: int
    physical_max: int
    unit: int
    unit_exponent: int
    signed: bool
    null_state: bool
    relative: bool
    is_array: bool = False
    count: int = 1                         # slots, for an array
    usages: tuple[int, ...] = ()           # 32-bit usages an array selects from
    application: int = 0                   # 32-bit usage of the enclosing application collection

    @property
    def full_usage(self) -> int:
        return (self.usage_page << 16) | self.usage

    @property
    def bit_end(self) -> int:
        return self.bit_offset + self.bit_size * self.count


@dataclass(slots=True)
class Report:
    """The fields of one (kind, report id); ``size`` in bytes includes the report-id byte."""

    kind: str
    report_id: int | None
    fields: list[Field] = field(default_factory=list)
    padding: list[tuple[int, int]] = field(default_factory=list)   # (bit offset, bit size)
    bit_size: int = 0
    _plan: tuple | None = field(default=None, repr=False)

    @property
    def size(self) -> int:
        return (self.bit_size + 7) // 8

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(name)

    def _compile(self, names: frozenset[str] | None = None) -> tuple:
        variables, arrays = [], []
        for f in self.fields:
            if names is not None and f.name not in names:
                continue
            if f.is_array:
                labels = tuple(U.full_usage_name(u) if u & 0xFFFF else None for u in f.usages)
                arrays.append((f.name, f.bit_offset, f.bit_size, f.count, f.logical_min,
                               (1 << f.bit_size) - 1, f.signed, labels, f.bit_end))
            else:
                variables.append((f.name, f.bit_offset, (1 << f.bit_size) - 1,
                                  (1 << (f.bit_size - 1)) if f.signed else 0, 1 << f.bit_size,
                                  f.bit_end))
        plan = (tuple(variables), tuple(arrays))
        if names is None:
            self._plan = plan
        return plan

    def decoder(self, names: Iterable[str]):
        """A decode function for only the named fields: the normaliser skips the vendor bytes
        (54 of the DS4's 76 fields), which halves the decode time."""
        plan = self._compile(frozenset(names))
        return lambda data: self.decode(data, _plan=plan)

    def decode(self, data: bytes | bytearray | Iterable[int], *,
               _plan: tuple | None = None) -> dict[str, int | frozenset[str]]:
        """Raw values by field name: an int per variable field (sign-extended where signed), the
        frozenset of active usage names per array field. Fields that lie beyond a short report
        are left out; bytes beyond the report are ignored."""
        variables, arrays = _plan or self._plan or self._compile()
        if not isinstance(data, (bytes, bytearray)):
            data = bytes(data)
        bits = len(data) * 8
        word = int.from_bytes(data, "little")
        out: dict[str, int | frozenset[str]] = {}
        for name, offset, mask, sign, span, end in variables:
            if end > bits:
                continue
            v = (word >> offset) & mask
            if v & sign:
                v -= span
            out[name] = v
        for name, offset, size, count, lmin, mask, signed, names, end in arrays:
            if end > bits:
                continue
            active = set()
            for k in range(count):
                v = (word >> (offset + k * size)) & mask
                if signed and size > 1 and v >> (size - 1):
                    v -= 1 << size
                i = v - lmin
                if 0 <= i < len(names) and names[i] is not None:
                    active.add(names[i])
            out[name] = frozenset(active)
        return out

    def encode(self, values: Mapping[str, int | Iterable[str]]) -> bytes:
        """The inverse of :meth:`decode` (fields not given are 0, padding is 0): used to build
        reports for fixtures and tests."""
        word = 0
        for f in self.fields:
            if f.name not in values:
                continue
            v = values[f.name]
            mask = (1 << f.bit_size) - 1
            if f.is_array:
                picked = list(v)  # type: ignore[arg-type]
                names = [U.full_usage_name(u) for u in f.usages]
                if len(picked) > f.count:
                    raise ValueError(f"{f.name}: at most {f.count} usages at once")
                for k, usage in enumerate(picked):
                    word |= (((names.index(usage) + f.logical_min) & mask)
                             << (f.bit_offset + k * f.bit_size))
            else:
                word |= (int(v) & mask) << f.bit_offset  # type: ignore[arg-type]
        data = bytearray(word.to_bytes(self.size, "little"))
        if self.report_id is not None:
            data[0] = self.report_id
        return bytes(data)


@dataclass
class ReportDescriptor:
    """A parsed descriptor: its reports by (kind, id) and its top-level application usages."""

    reports: dict[tuple[str, int | None], Report]
    applications: list[int]          # 32-bit usages of the top-level Application collections
    raw: bytes = b""

    @functools.cached_property
    def numbered(self) -> bool:
        """Reports carry a report id byte (asked for every report read: computed once)."""
        return any(rid is not None for _, rid in self.reports)

    @property
    def controller_application(self) -> int:
        """The first game-controller application (page << 16 | usage), else the first one,
        else 0."""
        games = [a for a in self.applications if (a >> 16, a & 0xFFFF) in U.GAME_CONTROLLER_USAGES]
        return (games or self.applications or [0])[0]

    @property
    def input_reports(self) -> dict[int | None, Report]:
        return {rid: r for (kind, rid), r in self.reports.items() if kind == INPUT}

    def report_for(self, data: bytes | bytearray) -> Report | None:
        """The input report that ``data`` (as read from the device) is an instance of."""
        if self.numbered:
            if not data:
                return None
            return self.reports.get((INPUT, data[0]))
        return self.reports.get((INPUT, None))

    def decode(self, data: bytes | bytearray) -> dict[str, int | frozenset[str]]:
        """Decode one input report; ``{}`` for a report id the descriptor does not declare."""
        report = self.report_for(data)
        return report.decode(data) if report is not None else {}

    @property
    def max_input_size(self) -> int:
        return max((r.size for r in self.input_reports.values()), default=0)

    @property
    def read_size(self) -> int:
        """Bytes to ask a device read for: the largest input report plus its id byte."""
        return max(64, self.max_input_size + 1)
