"""Where the music's beats come from, and how they reach the players.

Three sources mark beats, each on its own thread: OSC ``/vt/beat`` (a lighting desk, Ableton,
a drum pad), MIDI clock (24 pulses a quarter note, :class:`MidiClockBeats`) and ``[audio]
input``, an onset-strength tracker on the sound card (:class:`OnsetTracker` on a ring buffer
fed by sounddevice). Each gives a monotonic time; :class:`BeatInbox` queues them and the main
loop, once per tick, puts them on the output's frame axis (the frame being chosen at time
``now`` is ``frame``, so a beat at ``t`` lies at ``frame + (t - now) fps``) in the
:class:`~installation.texture.beat_play.BeatClock` every player of the show reads with
``[texture] on_beat = true``. A missing sound card or PortAudio is one line in the log: the
show goes on, with the other sources.
"""
from __future__ import annotations

import collections
import logging
import threading
import time

import numpy as np

from installation.texture.beat_play import BeatClock

log = logging.getLogger(__name__)

PULSES = 24  # MIDI clock pulses per quarter note (one beat)
HOP = 512  # audio samples between two onset-strength values
WINDOW = 1024  # samples in each spectrum
HISTORY_S = 2.0  # seconds of onset strength the adaptive threshold looks at
THRESHOLD = 6.0  # an onset stands this many median deviations above the recent median...
PEAK_SHARE = 0.3  # ...and at least this share of the recent strongest onset
MIN_GAP_S = 0.2  # two onsets at least this far apart (300 bpm at most)


class BeatInbox:
    """Beats from any thread as monotonic times, moved onto the frame axis by :meth:`tick`."""

    def __init__(self):
        self.clock = BeatClock()
        self._queue: collections.deque[float] = collections.deque(maxlen=64)
        self.counts: dict[str, int] = collections.Counter()
        self._lock = threading.Lock()

    def beat(self, t: float, source: str) -> None:
        with self._lock:
            self._queue.append(t)
            self.counts[source] += 1

    def tick(self, frame: int, now: float, fps: float) -> None:
        """Before output frame ``frame`` (shown about ``now``) is chosen."""
        self.clock.frame = frame
        with self._lock:
            heard, self._queue = list(self._queue), collections.deque(maxlen=64)
        for t in sorted(heard):
            self.clock.mark(frame + (t - now) * fps)


class MidiClockBeats:
    """MIDI clock to beats: every 24th pulse from a start (0xFA) or the first pulse heard."""

    def __init__(self, inbox: BeatInbox):
        self.inbox, self.pulses, self.running = inbox, 0, True

    def feed(self, status: int, t: float) -> None:
        if status == 0xFA:  # start: the next pulse is the first beat
            self.pulses, self.running = 0, True
        elif status == 0xFB:  # continue
            self.running = True
        elif status == 0xFC:  # stop
            self.running = False
        elif status == 0xF8 and self.running:
            if self.pulses % PULSES == 0:
                self.inbox.beat(t, "midi")
            self.pulses += 1


class OnsetTracker:
    """Onset strength (half-wave rectified spectral flux of log magnitudes) on a ring buffer of
    samples, peak-picked against the recent median plus ``THRESHOLD`` median deviations and a
    share of the recent strongest: a beat where a kick or a snare starts. ``on_onset(t)`` gets
    each onset's time (the hop's, on the clock of the samples fed: ``feed(samples, t_end)``)."""

    def __init__(self, rate: float, on_onset):
        self.rate, self.on_onset = float(rate), on_onset
        self._ring = np.zeros(WINDOW, np.float32)
        self._pending = np.zeros(0, np.float32)
        self._prev: np.ndarray | None = None
        self._window = np.hanning(WINDOW).astype(np.float32)
        keep = int(HISTORY_S * rate / HOP)
        self._strength: collections.deque[float] = collections.deque(maxlen=keep)
        self._last_onset = -1e9
        self._candidate: tuple[float, float] | None = None  # (time, strength) of a rising peak

    def feed(self, samples: np.ndarray, t_end: float) -> None:
        """Mono samples whose last one was taken at ``t_end``."""
        data = np.concatenate([self._pending, np.asarray(samples, np.float32).reshape(-1)])
        hops = data.size // HOP
        for k in range(hops):
            self._ring = np.concatenate([self._ring[HOP:], data[k * HOP:(k + 1) * HOP]])
            t = t_end - (data.size - (k + 1) * HOP) / self.rate
            self._hop(t)
        self._pending = data[hops * HOP:]

    def _hop(self, t: float) -> None:
        mag = np.log1p(100.0 * np.abs(np.fft.rfft(self._ring * self._window)))
        flux = 0.0 if self._prev is None else float(np.maximum(mag - self._prev, 0.0).sum())
        self._prev = mag
        history = np.asarray(self._strength) if self._strength else np.zeros(1)
        median = float(np.median(history))
        spread = float(np.median(np.abs(history - median))) + 1e-6
        level = max(median + THRESHOLD * spread, PEAK_SHARE * float(history.max()))
        warm = len(self._strength) >= self._strength.maxlen // 8  # a quarter second heard
        self._strength.append(flux)
        candidate = self._candidate
        if candidate is not None and flux < candidate[1]:  # the peak was the hop before
            self._candidate = None
            if candidate[0] - self._last_onset >= MIN_GAP_S:
                self._last_onset = candidate[0]
                self.on_onset(candidate[0])
        if warm and flux > level and (self._candidate is None or flux >= self._candidate[1]):
            self._candidate = (t - WINDOW / 2 / self.rate, flux)  # the window's middle


class AudioBeats:
    """``[audio] input``: a sounddevice input stream feeding an :class:`OnsetTracker`. No
    PortAudio, no such device or a stream that cannot open: one warning, no beats from audio."""

    def __init__(self, device: str, inbox: BeatInbox, clock=time.monotonic):
        self.stream = None
        try:
            import sounddevice  # PortAudio is loaded on import: missing, it raises OSError
            name = None if device == "default" else device
            rate = float(sounddevice.query_devices(name, "input")["default_samplerate"])
            tracker = OnsetTracker(rate, lambda t: inbox.beat(t, "audio"))

            def callback(data, frames, _time, _status):
                tracker.feed(data[:, 0], clock())

            self.stream = sounddevice.InputStream(device=name, channels=1, samplerate=rate,
                                                  blocksize=HOP, callback=callback)
            self.stream.start()
            log.info("audio beats from %s at %.0f Hz", device, rate)
        except Exception as exc:  # noqa: BLE001 - OSError, PortAudioError, ValueError
            self.stream = None
            log.warning("audio input %r: %s; the show plays on without beats from audio",
                        device, exc, extra={"part": "audio"})

    def close(self) -> None:
        if self.stream is not None:
            self.stream.stop()
            self.stream.close()


def open_beats(cfg, osc, stack, clock=time.monotonic) -> BeatInbox:
    """The run's beats: OSC's ``/vt/beat`` (where OSC listens) and ``[audio] input`` (closed
    by ``stack``) feed one inbox, stamped on ``clock`` (the gallery's); MIDI clock joins it
    where ``[midi]`` opens a port."""
    beats = BeatInbox()
    if osc.input is not None:
        osc.input.on_beat = lambda t: beats.beat(t, "osc")
    if cfg.audio.input != "none":
        stack.callback(AudioBeats(cfg.audio.input, beats, clock).close)
    return beats
