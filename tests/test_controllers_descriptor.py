"""Our HID report descriptor parser and decoder against hid-tools (GPL, used only here).

Every descriptor is parsed by both; the field layouts must agree (offset, size, usage, logical
range, null state, arrays), and random reports must decode to the same values field by field.
"""
from __future__ import annotations

import random
import zlib
from pathlib import Path

import pytest

from installation.controllers.descriptor import DescriptorError
from installation.controllers.parser import parse_descriptor
from installation.controllers.usages import full_usage_name

try:
    import hidtools.hid as hidtools_hid  # GPL: only ever imported by tests
except ImportError:                           # the builders below still serve other tests
    hidtools_hid = None
needs_hidtools = pytest.mark.skipif(hidtools_hid is None,
                                    reason="hid-tools (a test dependency) is not installed")

DS4_FILE = Path(__file__).resolve().parents[1] / "fixtures" / "controllers" / "ds4_usb.rdesc"


# --- a tiny descriptor builder ------------------------------------------------------------------

def _item(kind: int, tag: int, value: int | None = None, size: int | None = None) -> bytes:
    if value is None:
        return bytes([(tag << 4) | (kind << 2)])
    if size is None:
        size = next(n for n in (1, 2, 4) if -(1 << (8 * n - 1)) <= value < (1 << (8 * n - 1)))
    code = {1: 1, 2: 2, 4: 3}[size]
    return (bytes([(tag << 4) | (kind << 2) | code])
            + (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little"))


def usage_page(p): return _item(1, 0x0, p, 2 if p > 0xFF else 1)
def logical_min(v): return _item(1, 0x1, v)
def logical_max(v): return _item(1, 0x2, v)
def physical_min(v): return _item(1, 0x3, v)
def physical_max(v): return _item(1, 0x4, v)
def unit(v): return _item(1, 0x6, v)
def report_size(v): return _item(1, 0x7, v)
def report_id(v): return _item(1, 0x8, v)
def report_count(v): return _item(1, 0x9, v)
def push(): return _item(1, 0xA)
def pop(): return _item(1, 0xB)
def usage(u, size=None):
    return _item(2, 0x0, u, size or (4 if u > 0xFFFF else (2 if u > 0xFF else 1)))
def usage_min(u): return _item(2, 0x1, u, 2 if u > 0xFF else 1)
def usage_max(u): return _item(2, 0x2, u, 2 if u > 0xFF else 1)
def collection(t): return _item(0, 0xA, t)
def end_collection(): return _item(0, 0xC)
def input_(flags): return _item(0, 0x8, flags)
def output(flags): return _item(0, 0x9, flags)
def feature(flags): return _item(0, 0xB, flags)


DATA_VAR_ABS, CONST, ARRAY, NULL = 0x02, 0x01, 0x00, 0x40


def d(*parts: bytes) -> bytes:
    return b"".join(parts)


# 16-bit unsigned X/Y, signed 16-bit Rx/Ry, signed 8-bit Z, 8-position hat with null, 12
# buttons, 4 bits padding; no report id.
PAD_16BIT = d(
    usage_page(1), usage(5), collection(1),
    usage(0x30), usage(0x31), logical_min(0), logical_max(65535), report_size(16), report_count(2),
    input_(DATA_VAR_ABS),
    usage(0x33), usage(0x34), logical_min(-32768), logical_max(32767), report_count(2),
    input_(DATA_VAR_ABS),
    usage(0x32), logical_min(-127), logical_max(127), report_size(8), report_count(1),
    input_(DATA_VAR_ABS),
    usage(0x39), logical_min(0), logical_max(7), physical_min(0), physical_max(315), unit(0x14),
    report_size(4), report_count(1), input_(DATA_VAR_ABS | NULL), unit(0), physical_max(0),
    usage_page(9), usage_min(1), usage_max(12), logical_max(1), report_size(1), report_count(12),
    input_(DATA_VAR_ABS),
    report_size(4), report_count(1), input_(CONST),
    end_collection(),
)

# Several report ids; a 4-position hat; arrays (buttons and keyboard-style); Push/Pop; an
# extended (4-byte) usage; a Usage Page changed after its Usage; a simulation control; output
# and feature reports.
MULTI_REPORT = d(
    usage_page(1), usage(4), collection(1),
    report_id(1),
    usage(0x01), collection(0),
    usage(0x30), usage(0x31), logical_min(0), logical_max(255), report_size(8), report_count(2),
    input_(DATA_VAR_ABS),
    end_collection(),
    usage(0x39), logical_min(0), logical_max(3), physical_min(0), physical_max(270),
    report_size(4), report_count(1), input_(DATA_VAR_ABS | NULL),
    report_count(1), input_(CONST),
    push(), usage_page(2), usage(0xBB), logical_min(-100), logical_max(100), report_size(8),
    report_count(1), input_(DATA_VAR_ABS), pop(),
    report_id(2),
    usage_page(9), usage_min(1), usage_max(16), logical_min(0), logical_max(1), report_size(1),
    report_count(16), input_(DATA_VAR_ABS),
    usage(0x00010035, size=4), logical_min(0), logical_max(1023), report_size(10), report_count(1),
    input_(DATA_VAR_ABS),
    usage(0x32), usage_page(1), logical_min(-512), logical_max(511), report_size(10),
    report_count(1), input_(DATA_VAR_ABS),
    report_size(4), report_count(1), input_(CONST),
    report_id(3),
    usage_page(9), usage_min(1), usage_max(32), logical_min(1), logical_max(32), report_size(8),
    report_count(3), input_(ARRAY),
    usage_page(7), usage_min(0), usage_max(0x65), logical_min(0), logical_max(0x65), report_size(8),
    report_count(6), input_(ARRAY),
    report_id(4),
    usage_page(8), usage_min(1), usage_max(5), logical_max(1), report_size(1), report_count(5),
    output(DATA_VAR_ABS), report_size(3), report_count(1), output(CONST),
    report_id(5),
    usage_page(0xFF00), usage(0x20), logical_max(255), report_size(8), report_count(7),
    feature(DATA_VAR_ABS),
    end_collection(),
)

# Odd widths across byte boundaries: 10-bit X, Y, signed 12-bit Rz, 7 buttons, 4-position hat
# without null flag (still: out of range is centred), 5 bits padding.
ODD_WIDTHS = d(
    usage_page(1), usage(4), collection(1),
    usage(0x30), usage(0x31), logical_min(0), logical_max(1023), report_size(10), report_count(2),
    input_(DATA_VAR_ABS),
    usage(0x35), logical_min(-2048), logical_max(2047), report_size(12), report_count(1),
    input_(DATA_VAR_ABS),
    usage_page(9), usage_min(1), usage_max(7), logical_min(0), logical_max(1), report_size(1),
    report_count(7), input_(DATA_VAR_ABS),
    usage_page(1), usage(0x39), logical_min(0), logical_max(3), report_size(4), report_count(1),
    input_(DATA_VAR_ABS),
    report_size(5), report_count(1), input_(CONST),
    end_collection(),
)

BUILT = {"pad_16bit": PAD_16BIT, "multi_report": MULTI_REPORT, "odd_widths": ODD_WIDTHS}


def _descriptors():
    return dict(BUILT, ds4_usb=bytes.fromhex(DS4_FILE.read_text()))


# --- comparing with hid-tools -------------------------------------------------------------------

def _their_reports(raw: bytes):
    ht = hidtools_hid.ReportDescriptor.from_bytes(list(raw))
    kinds = {"input": ht.input_reports, "output": ht.output_reports, "feature": ht.feature_reports}
    out = {}
    for kind, reports in kinds.items():
        for rid, rep in reports.items():
            out[(kind, None if rid < 0 else rid)] = rep
    return out


def _their_fields(rep):
    return [f for f in rep if not f.is_const]


def _their_array_value(f, values):
    active = set()
    for v in values:
        i = v - f.logical_min
        if 0 <= i < len(f.usages) and f.usages[i] & 0xFFFF:
            active.add(full_usage_name(f.usages[i]))
    return frozenset(active)


@needs_hidtools
@pytest.mark.parametrize("name", sorted(_descriptors()))
def test_layout_matches_hidtools(name):
    raw = _descriptors()[name]
    ours = parse_descriptor(raw)
    theirs = _their_reports(raw)
    assert set(ours.reports) == set(theirs)
    for key, rep in theirs.items():
        mine = ours.reports[key]
        assert mine.bit_size == rep.bitsize, key
        tf = _their_fields(rep)
        assert len(mine.fields) == len(tf), key
        for a, b in zip(mine.fields, tf):
            where = f"{name} {key} {a.name}"
            assert a.bit_offset == b.start, where
            assert a.bit_size == b.size, where
            assert a.logical_min == b.logical_min, where
            assert a.logical_max == b.logical_max, where
            assert a.physical_min == b.physical_min, where
            assert a.physical_max == b.physical_max, where
            assert a.null_state == b.is_null, where
            assert a.is_array == b.is_array, where
            if a.is_array:
                assert a.count == b.count and list(a.usages) == list(b.usages), where
            else:
                assert a.full_usage == b.usage, where


@needs_hidtools
@pytest.mark.parametrize("name", sorted(_descriptors()))
def test_random_reports_decode_like_hidtools(name):
    raw = _descriptors()[name]
    ours = parse_descriptor(raw)
    theirs = _their_reports(raw)
    rng = random.Random(zlib.crc32(name.encode()))
    for (kind, rid), rep in theirs.items():
        mine = ours.reports[(kind, rid)]
        for _ in range(200):
            data = bytearray(rng.getrandbits(8) for _ in range(mine.size))
            if rid is not None:
                data[0] = rid
            if kind == "input":
                got = ours.decode(bytes(data))
            else:
                got = mine.decode(bytes(data))
            for a, b in zip(mine.fields, _their_fields(rep)):
                values = b.get_values(list(data))
                want = _their_array_value(b, values) if b.is_array else values[0]
                assert got[a.name] == want, (name, kind, rid, a.name, data.hex())


def test_field_names_and_attributes_ds4():
    desc = parse_descriptor(bytes.fromhex(DS4_FILE.read_text()))
    assert desc.applications == [0x00010005]
    rep = desc.input_reports[1]
    names = [f.name for f in rep.fields]
    assert names[:6] == ["X", "Y", "Z", "Rz", "Hat switch", "Button 1"]
    assert "Button 14" in names and "Rx" in names and "Ry" in names
    hat = rep.field("Hat switch")
    assert (hat.bit_offset, hat.bit_size, hat.logical_min, hat.logical_max) == (40, 4, 0, 7)
    assert hat.null_state and (hat.physical_min, hat.physical_max) == (0, 315)
    assert rep.size == 64 and len(set(names)) == len(names)
    x = rep.field("X")
    assert not x.signed and (x.logical_min, x.logical_max) == (0, 255)


def test_built_attributes():
    desc = parse_descriptor(PAD_16BIT)
    assert not desc.numbered
    rep = desc.input_reports[None]
    assert rep.field("Rx").signed and rep.field("Z").signed and not rep.field("X").signed
    assert (rep.field("X").bit_size, rep.field("X").logical_max) == (16, 65535)
    assert rep.padding == [(rep.bit_size - 4, 4)]
    multi = parse_descriptor(MULTI_REPORT)
    assert sorted(r for r in multi.input_reports) == [1, 2, 3]
    assert multi.input_reports[1].field("Throttle").logical_min == -100
    # Push/Pop restored the Generic Desktop page: the next usages are buttons and Rz/Z
    r2 = multi.input_reports[2]
    assert r2.field("Rz").usage_page == 1 and r2.field("Z").usage_page == 1
    arrays = [f for f in multi.input_reports[3].fields if f.is_array]
    assert [f.name for f in arrays] == ["Button array", "Keyboard array"]


def test_array_decodes_to_active_usages():
    rep = parse_descriptor(MULTI_REPORT).input_reports[3]
    data = rep.encode({"Button array": ["Button 3", "Button 17"],
                       "Keyboard array": ["Keyboard 0x0004"]})
    out = parse_descriptor(MULTI_REPORT).decode(data)
    assert out["Button array"] == {"Button 3", "Button 17"}
    assert out["Keyboard array"] == {"Keyboard 0x0004"}      # index 0 ("no event") is not a usage
    assert out == rep.decode(data)


def test_encode_decode_roundtrip_signed():
    rep = parse_descriptor(ODD_WIDTHS).input_reports[None]
    values = {"X": 1023, "Y": 5, "Rz": -2048, "Button 7": 1, "Hat switch": 2}
    assert {k: v for k, v in rep.decode(rep.encode(values)).items() if k in values} == values


def test_short_report_leaves_out_missing_fields_and_unknown_id_is_empty():
    desc = parse_descriptor(MULTI_REPORT)
    assert set(desc.decode(bytes([1, 10]))) == {"X"}
    assert desc.decode(bytes([9, 1, 2, 3])) == {}
    assert desc.decode(b"") == {}


def test_long_items_and_trailing_zero_are_skipped():
    raw = PAD_16BIT[:4] + bytes([0xFE, 2, 0x10, 0xAA, 0xBB]) + PAD_16BIT[4:] + b"\x00"
    a, b = parse_descriptor(raw), parse_descriptor(PAD_16BIT)
    assert [f for f in a.input_reports[None].fields] == [f for f in b.input_reports[None].fields]


def test_bad_descriptors_raise_descriptor_error():
    with pytest.raises(DescriptorError):
        parse_descriptor(bytes([0x26, 0xFF]))           # truncated Logical Maximum
    with pytest.raises(DescriptorError):
        parse_descriptor(pop())
    assert issubclass(DescriptorError, ValueError)


def test_subset_decoder_matches_full_decode():
    desc = parse_descriptor(MULTI_REPORT)
    rng = random.Random(3)
    for rid, rep in desc.input_reports.items():
        names = [f.name for f in rep.fields][::2]
        sub = rep.decoder(names)
        for _ in range(50):
            data = bytes([rid] + [rng.getrandbits(8) for _ in range(rep.size - 1)])
            full = rep.decode(data)
            assert sub(data) == {k: full[k] for k in names}
