"""``installation midi``: list MIDI input ports, or record a performance to a JSON Lines file.

The recording is what ``[midi] port = "replay:FILE"`` and ``synth --controller
midi:replay:FILE`` play back (installation/controllers/midi_recording.py); the file appears
whole when the recording ends, Ctrl-C ends it keeping what was played, and a full disk leaves
nothing (the atomic writer). MIDI clock is recorded too (a replay
marks its beats). A machine with no MIDI system, or no port, is one line and exit 2.
"""
from __future__ import annotations

import argparse
import queue
import sys
import time

from installation.commands import HelpFormatter
from installation.commands.options import add_record
from installation.errors import UserError

clock = time.monotonic  # the recording's time base (a test's fake port plays on its own)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "midi", help="list MIDI input ports, or record one (--record FILE)",
        description="List the MIDI input ports (mido over python-rtmidi), or record the "
                    "messages of one to a JSON Lines file for [midi] port = \"replay:FILE\" "
                    "and synth --controller midi:replay:FILE.",
        formatter_class=HelpFormatter)
    add_record(p, "port's messages")
    p.add_argument("--port", default="auto", metavar="NAME",
                   help="the port to record: auto (the first) or part of its name")
    p.set_defaults(handler=run)


def input_names() -> list[str]:
    try:
        import mido
        return list(mido.get_input_names())
    except Exception as exc:  # noqa: BLE001 - no rtmidi, no ALSA sequencer: the same answer
        raise UserError(f"no MIDI system here ({str(exc).splitlines()[0][:160]}); on Linux "
                        "load the ALSA sequencer (modprobe snd-seq) and plug the controller "
                        "in") from None


def run(args: argparse.Namespace) -> int:
    names = input_names()
    if not args.record:
        print("\n".join(names) if names else "no MIDI input ports")
        return 0
    wanted = [n for n in names if args.port == "auto" or args.port in n]
    if not wanted:
        which = "at all" if args.port == "auto" else f"named {args.port!r}"
        raise UserError(f"no MIDI input port {which} (ports: {', '.join(names) or 'none'}); "
                        "plug the controller in or give --port NAME")
    import mido

    from installation.controllers.midi_recording import MidiRecordingWriter
    messages: queue.Queue = queue.Queue()
    start = clock()
    with MidiRecordingWriter(args.record, wanted[0]) as writer, mido.open_input(
            wanted[0], callback=lambda m: messages.put((clock(), bytes(m.bytes())))):
        print(f"recording {wanted[0]} for {args.seconds:g} s to {args.record}", file=sys.stderr)
        count = 0
        while True:
            left = args.seconds - (clock() - start)
            try:  # once the time is up, what arrived within it is still written
                t, data = (messages.get(timeout=min(left, 0.2)) if left > 0
                           else messages.get_nowait())
            except queue.Empty:
                if left <= 0:
                    break
                continue
            if t - start <= args.seconds:
                writer.write(t - start, data)
                count += 1
    print(f"{count} messages recorded", file=sys.stderr)
    return 0
