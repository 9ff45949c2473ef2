"""Shutdown soak: N runs of a 5 s gallery, each must exit 0 within 3 s of its deadline.

    .venv/bin/python benchmarks/shutdown.py [N]        (default 50)

Issue 25 saw ``run --seconds`` end with rc 134 ("terminate called without an active
exception": a daemon thread inside native code as the process exited) once in 9 runs and hang
40 s once in about 20. Each run here is the real console script, ``installation run --config
... --seconds 5``, on a gallery with every thread a show has: the replay camera recording a
visitor clip (motion trigger) while its live analysis runs, the catalog preparing a library
clip, the status server and OSC in. The deadline is SECONDS after the camera says it is open
(its part starts just before the loop and says so once the file is open: a little after the
loop's start, so ``late`` is if anything counted short by that). The overrun is from there to
the process's exit, in two parts: ``late``, the loop's own end (its "stopping after N frames")
past the deadline, a tick in progress finishing, and ``exit``, from that line to the exit
(parts joined, the recording made whole, GL and the server closed). Floor of ``exit``,
measured in the same run: a process that imports the same libraries, says the same line and
leaves at once (``os._exit``, as the console script does past native threads): the pipe and
the reaping of a process this size, no shutdown work at all.
"""
from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[0] = str(ROOT)  # benchmarks/render.py must not shadow the render package

from capture import ClipLibrary, Recorder, load_clip  # noqa: E402

SECONDS = 5
ALLOWED = 3.0  # seconds past the deadline
HANG = 60.0  # a run not gone this long after its start plus SECONDS is killed: a hang
STOP_LINE = "stopping after"
OPEN_LINE = " open: "  # the camera part's first line: "camera SPEC open: WxH at F fps"
FLOOR = ("import cv2, moderngl, numpy, scipy.optimize, aiohttp, pythonosc; "
         "import installation.cli; import os, sys; print('stopping after 0 frames', "
         "file=sys.stderr, flush=True); os._exit(0)")


def gallery(folder: Path) -> Path:
    """A config of a gallery with every kind of thread, and its library of one clip."""
    clips = ROOT / "fixtures" / "clips"
    frames = load_clip(str(clips / "pendulum.avi")).frames
    rec = Recorder(ClipLibrary(str(folder / "library"))).start(
        "calm", fps=30.0, size=(frames.shape[2], frames.shape[1]), source="fixture")
    for f in frames:
        rec.write(f)
    rec.finish()
    config = folder / "gallery.toml"
    config.write_text(
        f'[camera]\nsource = "replay:{clips / "back_and_forth.avi"}"\n'
        f'[library]\nstore = "{folder / "library"}"\n'
        '[recording]\nseconds = 3\ntrigger = "motion"\nmotion_threshold = 0.005\n'
        'cooldown_seconds = 1\n'
        '[display]\noutput = "headless"\nsize = [160, 120]\n'
        '[controller]\ndevice = "none"\n'
        '[status]\nlisten = "127.0.0.1:0"\n'
        '[osc]\nlisten = "127.0.0.1:0"\n'
        f'[logging]\npath = "{folder / "log.jsonl"}"\n')
    return config


def timed(command: list[str]) -> tuple[int | None, float | None, float | None, float]:
    """(exit code or None for a hang, seconds the stop line came past the deadline, seconds
    from the stop line to the exit, seconds in all) of one process; None where a line never
    came. Its stderr is read as it comes."""
    started = time.monotonic()
    proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, errors="replace")
    said: dict[str, float] = {}

    def read() -> None:
        for line in proc.stderr:
            for key in (OPEN_LINE, STOP_LINE):
                if key in line and key not in said:
                    said[key] = time.monotonic()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        rc = proc.wait(timeout=SECONDS + HANG)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        rc = None
    ended = time.monotonic()
    reader.join(timeout=5)
    stop = said.get(STOP_LINE)
    late = stop - said[OPEN_LINE] - SECONDS if stop and OPEN_LINE in said else None
    return rc, late, (ended - stop) if stop else None, ended - started


def _s(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def main() -> int:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    python = sys.executable
    script = str(Path(python).with_name("installation"))
    floor = statistics.median(timed([python, "-c", FLOOR])[2] for _ in range(3))
    rows = []
    print(f"{'run':>4} {'rc':>5} {'late s':>7} {'exit s':>7} {'overrun s':>10} {'wall s':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(runs):
            folder = Path(tmp) / f"run{i}"
            folder.mkdir()
            rc, late, leave, wall = timed([script, "run", "--config", str(gallery(folder)),
                                           "--seconds", str(SECONDS)])
            overrun = late + leave if late is not None and leave is not None else None
            rows.append((rc, late, leave, overrun))
            print(f"{i:>4} {'hang' if rc is None else rc:>5} {_s(late):>7} {_s(leave):>7} "
                  f"{_s(overrun):>10} {wall:>7.1f}", flush=True)
    good = sum(rc == 0 and o is not None and o <= ALLOWED for rc, _, _, o in rows)
    print()
    print(f"{'figure':<40} {'value':>8} {'floor':>8} {'ratio':>7}")
    for name, column, bottom in (("late: loop end past deadline s", 1, None),
                                 ("exit: stop line to exit s", 2, floor),
                                 ("overrun: deadline to exit s", 3, floor)):
        values = [r[column] for r in rows if r[column] is not None]
        for what, value in (("median", statistics.median(values)), ("max", max(values))):
            ratio = f"{value / bottom:>7.1f}" if bottom else f"{'':>7}"
            print(f"{name + ' ' + what:<40} {value:>8.2f} {_s(bottom):>8} {ratio}")
    print(f"{'runs exit 0 within 3 s':<40} {f'{good}/{runs}':>8}")
    print(f"{'exit codes seen':<40} {', '.join(sorted({str(r[0]) for r in rows})):>8}")
    return 0 if good == runs else 1


if __name__ == "__main__":
    sys.exit(main())
