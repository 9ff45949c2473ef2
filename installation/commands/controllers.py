"""``installation controllers``: list game controllers, or record one to a JSON Lines file.

Listing must be quick and must work with no controller (or no hidapi) at all: a gallery
technician runs it to see whether the controller is seen and which /dev/hidraw node it has.
Recording writes the format that ``--controller replay:FILE`` plays back (see
installation/controllers/recording.py); each line is flushed, so Ctrl-C keeps what was recorded.
"""
from __future__ import annotations

import argparse
import sys
import time

from installation.commands import HelpFormatter
from installation.commands.options import add_record
from installation.errors import UserError

# The recording's time base; a test replaces it with the clock its fake device plays on, so
# the recorded timestamps can be checked exactly instead of against the wall clock.
clock = time.monotonic


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "controllers", help="list game controllers, or record one (--record FILE)",
        description="List the HID game controllers (usage page 1, usage 4 joystick or 5 game pad) "
                    "that hidapi sees, or record the reports of one to a JSON Lines file for "
                    "--controller replay:FILE.",
        formatter_class=HelpFormatter)
    add_record(p, "controller's reports")
    p.add_argument("--device", metavar="PATH",
                   help="record this device path (e.g. /dev/hidraw3) instead of the first "
                        "controller")
    p.add_argument("--backend", choices=("auto", "hidraw", "hid"), default="auto",
                   help="hidapi backend: hidraw (/dev/hidraw, Linux), hid (libusb)")
    p.set_defaults(handler=run)


def _source(backend: str):
    """The device source (a seam for tests, which put a fake hidapi backend here)."""
    from capture.errors import BackendNotInstalled
    from installation.controllers.hidapi import HidapiSource, load_backend
    try:
        return HidapiSource(load_backend(backend))
    except BackendNotInstalled as exc:
        raise UserError(f"{exc}") from exc


def run(args: argparse.Namespace) -> int:
    source = _source(args.backend)
    if args.record:
        return _record(source, args)
    return _list(source)


def _list(source) -> int:
    from installation.controllers.hidapi import find_controllers
    found = find_controllers(source, include_unknown=True)
    if not found:
        print(f"no game controllers found (backend {source.name})")
        return 0
    print(f"{'path':<22} {'vid:pid':<10} {'product':<32} usage")
    for info in found:
        usage = info.usage_str + (f"  [{info.note}]" if info.note else "")
        print(f"{info.path_str:<22} {info.vendor_id:04x}:{info.product_id:04x}  "
              f"{(info.product or '-')[:32]:<32} {usage}")
    return 0


def _record(source, args) -> int:
    from installation.controllers.hidapi import close_quietly, find_controllers
    from installation.controllers.parser import parse_descriptor
    from installation.controllers.recording import RecordingWriter
    found = find_controllers(source)
    if args.device:
        want = args.device.encode()
        found = [i for i in found if i.path == want] or \
            [i for i in source.enumerate() if i.path == want]
        if not found:
            raise UserError(f"no HID device at {args.device}; run 'installation controllers' "
                            "to list them")
    if not found:
        raise UserError("no game controller found; plug one in (and check /dev/hidraw* "
                        "permissions) or pass --device PATH")
    info = found[0]
    dev = source.open(info)
    try:
        dev.set_nonblocking(True)
        descriptor = bytes(dev.get_report_descriptor())
        size = parse_descriptor(descriptor).read_size
        print(f"recording {info.product or info.path_str} ({info.path_str}) for {args.seconds:g} s "
              f"to {args.record}", file=sys.stderr)
        with RecordingWriter(args.record, descriptor, vendor_id=info.vendor_id,
                             product_id=info.product_id, product=info.product) as writer:
            t0 = clock()
            try:
                while (now := clock() - t0) < args.seconds:
                    wait_ms = max(1, min(50, int((args.seconds - now) * 1000)))
                    data = dev.read(size, wait_ms)
                    if data:
                        writer.write(clock() - t0, data)
            except KeyboardInterrupt:
                pass
            except OSError as exc:
                print(f"controller lost after {clock() - t0:.1f} s ({exc}); "
                      f"kept {writer.count} reports", file=sys.stderr)
            print(f"{writer.count} reports written to {args.record}", file=sys.stderr)
    finally:
        close_quietly(dev)
    return 0
