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

from dataclasses import dataclass, field
from typing import Iterable, Mapping

from installation.controllers import usages as U

INPUT, OUTPUT, FEATURE = "input", "output", "feature"
_MAIN_KIND = {0x8: INPUT, 0x9: OUTPUT, 0xB: FEATURE}


class DescriptorError(ValueError):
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
                    word |= ((names.index(usage) + f.logical_min) & mask) << (f.bit_offset + k * f.bit_size)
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

    @classmethod
    def parse(cls, data: bytes | bytearray | Iterable[int]) -> "ReportDescriptor":
        return _Parser(bytes(data)).run()

    @classmethod
    def from_hex(cls, text: str) -> "ReportDescriptor":
        return cls.parse(bytes.fromhex(text.replace(",", " ").replace("0x", "")))

    @property
    def numbered(self) -> bool:
        return any(rid is not None for _, rid in self.reports)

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


# --------------------------------------------------------------------------------------------
# parsing

def _signed(value: int, nbytes: int) -> int:
    bits = 8 * nbytes
    if nbytes and value >> (bits - 1):
        return value - (1 << bits)
    return value


@dataclass
class _Globals:
    usage_page: int = 0
    logical_min: int = 0
    logical_max_raw: tuple[int, int] = (0, 0)     # (value, size) so it can be sign-extended late
    physical_min: int = 0
    physical_max_raw: tuple[int, int] = (0, 0)
    unit: int = 0
    unit_exponent: int = 0
    report_size: int = 0
    report_count: int = 0
    report_id: int | None = None

    def copy(self) -> "_Globals":
        return _Globals(**{k: getattr(self, k) for k in self.__dataclass_fields__})

    def resolved_max(self, raw: tuple[int, int], minimum: int) -> int:
        value, size = raw
        return _signed(value, size) if minimum < 0 else value


class _Parser:
    def __init__(self, data: bytes) -> None:
        self.data = data
        self.g = _Globals()
        self.stack: list[_Globals] = []
        self._reset_locals()
        self.reports: dict[tuple[str, int | None], Report] = {}
        self.names: dict[tuple[str, int | None], dict[str, int]] = {}
        self.applications: list[int] = []
        self.depth = 0
        self.application_stack: list[int] = []

    def _reset_locals(self) -> None:
        self.usages: list[tuple[int, bool]] = []      # (32-bit usage, extended)
        self.usage_min: tuple[int, bool] | None = None
        self.usage_max: tuple[int, bool] | None = None

    def items(self):
        data, i, n = self.data, 0, len(self.data)
        while i < n:
            head = data[i]
            if head == 0xFE:                          # long item: size, tag, payload
                if i + 2 >= n:
                    raise DescriptorError(f"truncated long item at byte {i}")
                i += 3 + data[i + 1]
                continue
            size = (0, 1, 2, 4)[head & 3]
            if i + 1 + size > n:
                raise DescriptorError(f"truncated item 0x{head:02x} at byte {i}")
            if head == 0 and i == n - 1:
                return                                # some devices end with a stray 0
            value = int.from_bytes(data[i + 1:i + 1 + size], "little")
            yield (head >> 2) & 3, head >> 4, value, size
            i += 1 + size

    def _pending_usages(self) -> tuple[list[int], int, int]:
        """Usages of the pending main item. A short usage got the page current when it was
        declared; if the page changed since, the trailing short usages take the new page, back
        to the first one that already has it (what hid-tools and the kernel do)."""
        page = self.g.usage_page << 16
        out = [u for u, _ in self.usages]
        for k in range(len(out) - 1, -1, -1):
            if self.usages[k][1]:
                continue
            if out[k] & 0xFFFF0000 == page:
                break
            out[k] = (out[k] & 0xFFFF) | page
        umin = umax = 0
        if self.usage_min is not None and self.usage_max is not None:
            (vmin, emin), (vmax, emax) = self.usage_min, self.usage_max
            umin = vmin if emin else (vmin & 0xFFFF) | page
            umax = vmax if emax else (vmax & 0xFFFF) | page
        return out, umin, umax

    def _report(self, kind: str) -> Report:
        key = (kind, self.g.report_id)
        if key not in self.reports:
            self.reports[key] = Report(kind, self.g.report_id,
                                       bit_size=8 if self.g.report_id is not None else 0)
            self.names[key] = {}
        return self.reports[key]

    def _unique(self, key, name: str) -> str:
        seen = self.names[key]
        seen[name] = seen.get(name, 0) + 1
        return name if seen[name] == 1 else f"{name}#{seen[name]}"

    def _main(self, kind: str, flags: int) -> None:
        g = self.g
        report = self._report(kind)
        key = (kind, g.report_id)
        size, count = g.report_size, g.report_count
        usages, umin, umax = self._pending_usages()
        total = size * count
        if flags & 0x01 or size == 0 or count == 0:       # constant: padding
            if total:
                report.padding.append((report.bit_size, total))
            report.bit_size += total
            return
        signed = g.logical_min < 0 and size > 1
        common = dict(
            kind=kind, report_id=g.report_id, bit_size=size,
            logical_min=g.logical_min,
            logical_max=g.resolved_max(g.logical_max_raw, g.logical_min),
            physical_min=g.physical_min,
            physical_max=g.resolved_max(g.physical_max_raw, g.physical_min),
            unit=g.unit, unit_exponent=g.unit_exponent, signed=signed,
            null_state=bool(flags & 0x40), relative=bool(flags & 0x04),
            application=self.application_stack[0] if self.application_stack else 0,
        )
        if flags & 0x02:                                  # variable: one field per element
            if umin and umax:
                seq = [min(umin + k, umax) for k in range(count)]
            elif usages:
                seq = [usages[min(k, len(usages) - 1)] for k in range(count)]
            else:
                seq = [g.usage_page << 16] * count
            for k, u in enumerate(seq):
                report.fields.append(Field(
                    name=self._unique(key, U.full_usage_name(u)),
                    usage_page=u >> 16, usage=u & 0xFFFF,
                    bit_offset=report.bit_size + k * size, **common))
        else:                                             # array: indices into a usage list
            if umin and umax:
                usages = list(range(umin, umax + 1))
            page = (usages[0] >> 16) if usages else g.usage_page
            report.fields.append(Field(
                name=self._unique(key, f"{U.page_name(page)} array"),
                usage_page=page, usage=0, bit_offset=report.bit_size,
                is_array=True, count=count, usages=tuple(usages), **common))
        report.bit_size += total

    def run(self) -> ReportDescriptor:
        for kind, tag, value, size in self.items():
            g = self.g
            if kind == 0:                                  # main
                if tag in _MAIN_KIND:
                    self._main(_MAIN_KIND[tag], value)
                elif tag == 0xA:                           # Collection
                    usages, _, _ = self._pending_usages()
                    if value == 0x01:                      # Application
                        usage = usages[-1] if usages else 0
                        if not self.application_stack:
                            self.applications.append(usage)
                        self.application_stack.append(usage)
                    else:
                        self.application_stack.append(
                            self.application_stack[-1] if self.application_stack else 0)
                    self.depth += 1
                elif tag == 0xC:                           # End Collection
                    self.depth = max(0, self.depth - 1)
                    if self.application_stack:
                        self.application_stack.pop()
                self._reset_locals()
            elif kind == 1:                                # global
                if tag == 0x0:
                    g.usage_page = value
                elif tag == 0x1:
                    g.logical_min = _signed(value, size)
                elif tag == 0x2:
                    g.logical_max_raw = (value, size)
                elif tag == 0x3:
                    g.physical_min = _signed(value, size)
                elif tag == 0x4:
                    g.physical_max_raw = (value, size)
                elif tag == 0x5:
                    g.unit_exponent = value - 16 if value > 7 else value
                elif tag == 0x6:
                    g.unit = value
                elif tag == 0x7:
                    g.report_size = value
                elif tag == 0x8:
                    if value == 0:
                        raise DescriptorError("Report ID 0 is reserved")
                    g.report_id = value
                elif tag == 0x9:
                    g.report_count = value
                elif tag == 0xA:
                    self.stack.append(g.copy())
                elif tag == 0xB:
                    if not self.stack:
                        raise DescriptorError("Pop without Push")
                    self.g = self.stack.pop()
            elif kind == 2:                                # local
                if tag == 0x0:
                    self.usages.append((value if size == 4 else (g.usage_page << 16) | value,
                                        size == 4))
                elif tag == 0x1:
                    self.usage_min = (value if size == 4 else (g.usage_page << 16) | value,
                                      size == 4)
                elif tag == 0x2:
                    self.usage_max = (value if size == 4 else (g.usage_page << 16) | value,
                                      size == 4)
                # designators, strings and delimiters do not change the layout
        return ReportDescriptor(self.reports, self.applications, self.data)
