"""The item walk of the report descriptor parser (HID 1.11, 6.2.2); see descriptor.py for the
model it builds and for the choices where parsers differ.

Kept apart from the field model and decoder so each file has one job: this one turns items
into fields and bit offsets, descriptor.py turns report bytes into values.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from installation.controllers import usages as U
from installation.controllers.descriptor import (
    _MAIN_KIND,
    DescriptorError,
    Field,
    Report,
    ReportDescriptor,
)

# What a descriptor may declare, as the Linux kernel bounds it (hid-core.c): a device can send
# any bytes, and a Report Count or usage range in the billions must be refused, not expanded.
MAX_DESCRIPTOR_BYTES = 4096     # HID_MAX_DESCRIPTOR_SIZE
MAX_REPORT_BYTES = 16384        # HID_MAX_BUFFER_SIZE: the largest report, id byte included
MAX_USAGES = 12288              # HID_MAX_USAGES: Report Count and usages of one main item
MAX_REPORT_SIZE = 256           # bits of one element (the kernel refuses more)
MAX_ELEMENTS = 65536            # fields and array usages of the whole descriptor


def parse_descriptor(data: bytes | bytearray | Iterable[int]) -> ReportDescriptor:
    """The descriptor's reports and applications; DescriptorError where it is malformed or
    declares more than the kernel would accept."""
    data = bytes(data)
    if len(data) > MAX_DESCRIPTOR_BYTES:
        raise DescriptorError(f"report descriptor of {len(data)} bytes; a HID descriptor has at "
                              f"most {MAX_DESCRIPTOR_BYTES}")
    return _Parser(data).run()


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
        self.elements = 0                             # fields and array usages so far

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
        self._check_bounds(report, size, count, umin, umax)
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

    def _check_bounds(self, report: Report, size: int, count: int, umin: int, umax: int) -> None:
        """Refuse what no real device declares, before any of it is expanded."""
        if size > MAX_REPORT_SIZE:
            raise DescriptorError(f"Report Size {size} bits; at most {MAX_REPORT_SIZE}")
        if count > MAX_USAGES:
            raise DescriptorError(f"Report Count {count}; at most {MAX_USAGES}")
        span = umax - umin + 1 if umin and umax else 0
        if span > MAX_USAGES:
            raise DescriptorError(f"usage range of {span} usages; at most {MAX_USAGES}")
        if (report.bit_size + size * count + 7) // 8 > MAX_REPORT_BYTES:
            raise DescriptorError(f"a report longer than {MAX_REPORT_BYTES} bytes")
        self.elements += count + max(span, len(self.usages))
        if self.elements > MAX_ELEMENTS:
            raise DescriptorError(f"more than {MAX_ELEMENTS} fields and usages in all")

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
