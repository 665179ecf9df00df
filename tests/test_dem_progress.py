"""dem/progress.py, the one progress display of a DEM run: a line every LINE_EVERY seconds (and
when a phase starts) where stderr is a file, a pipe or a terminal of zero columns, a bar on a
terminal (a pty from the `pty` module), and the time-left estimate.  No LAMMPS: the display is
fed the states a run reports at its segment boundaries, on a clock of its own."""

from __future__ import annotations

import fcntl
import os
import pty
import struct
import termios
import threading
from types import SimpleNamespace

import pytest

from dem import progress as P

#: A run of production limit 60 and target 2 %, at 0.5 time units per wall second.
POLICY = SimpleNamespace(plan=SimpleNamespace(dem=SimpleNamespace(target_se=0.02, max_time=60.0)), unit="t",
                         horizon=80.0, in_units=lambda t: t)


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def feed(display, clock, seconds: float, every: float = 0.08):
    """The boundaries of a 20 s run (one every 0.08 s): 5 s shear, then production with an
    error of s/p that falls as the inverse square root of its length."""
    t_prod0 = None
    while clock.now < seconds:
        clock.now += every
        t = 0.5 * clock.now
        if clock.now < 5:
            display.update("shear", t, float("nan"), float("nan"))
        else:
            t_prod0 = 2.5 if t_prod0 is None else t_prod0
            dur = t - t_prod0
            display.update("prod", t, 0.40, 0.04 / max(dur, 1e-3) ** 0.5, t_prod0)
    display.close()


class Terminal:
    """A pty of ``columns`` columns: ``stream`` writes to it, a thread reads what arrives."""

    def __init__(self, columns: int):
        self.master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
        self.stream = os.fdopen(slave, "w", buffering=1)
        self.chunks = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        while True:
            try:
                chunk = os.read(self.master, 1 << 16)
            except OSError:   # the slave side closed
                return
            if not chunk:
                return
            self.chunks.append(chunk)

    def text(self) -> str:
        """Close the terminal; all it received."""
        self.stream.close()
        self.thread.join(timeout=5)
        os.close(self.master)
        return b"".join(self.chunks).decode(errors="replace")


def test_redirected_to_a_file_one_line_per_phase_start_and_every_30_s(tmp_path):
    clock = Clock()
    with (tmp_path / "err.txt").open("w") as f:
        feed(P.Progress(POLICY, stream=f, clock=clock), clock, 100.0)
    text = (tmp_path / "err.txt").read_text()
    assert "\r" not in text
    lines = text.splitlines()
    # 1250 boundaries in 100 s: a line when shear starts, when production starts, then every 30 s
    assert len(lines) == 5, lines
    assert lines[0].startswith("run: t = 0.0, shearing to steady state")
    assert all("production" in ln and "s/p = 0.4000 ± " in ln for ln in lines[1:])
    assert "target 2 %" in lines[-1]


def test_a_line_when_the_first_estimate_of_s_p_is_there():
    lines = []
    clock = Clock()
    d = P.Progress(POLICY, say=lines.append, clock=clock)
    nan = float("nan")
    for k, (phase, se) in enumerate([("shear", nan), ("prod", nan), ("prod", nan), ("prod", 0.01), ("prod", 0.009)]):
        clock.now = 2.0 * k
        d.update(phase, float(k), 0.4 if se == se else nan, se, 1.0)
    assert len(lines) == 3 and "s/p" not in lines[1] and "s/p = 0.4000 ± 0.0100" in lines[2]


def test_time_left_where_the_target_is_in_reach_else_says_it_is_not():
    clock = Clock()
    d = P.Progress(POLICY, say=lambda line: None, clock=clock)
    d.estimate(10.0, 0.4, 0.01, 0.0)          # the first state: the speed is measured from it
    clock.now = 10.0
    e = d.estimate(15.0, 0.4, 0.016, 5.0)     # 10 units of production, 4 % error, 0.5 units/s
    # 4 % -> 2 % needs 4 times the production: 40, i.e. 30 more units, 60 s at 0.5 units/s
    assert e["need"] == pytest.approx(40.0) and e["reach"] and e["left"] == pytest.approx(60.0)
    assert "about 60 s left" in d.line("prod", 15.0, e)
    e = d.estimate(15.0, 0.4, 0.04, 5.0)      # 10 % error: 250 units needed, more than 60
    assert not e["reach"]
    line = d.line("prod", 15.0, e)
    assert "out of reach" in line and "(1 min 40 s left)" in line   # 50 more units to the limit


def test_on_a_terminal_a_bar_and_no_lines():
    term = Terminal(80)
    clock = Clock()
    d = P.Progress(POLICY, stream=term.stream, clock=clock)
    assert d.bar is not None
    feed(d, clock, 20.0)
    text = term.text()
    assert "\r" in text and "s/p=0.4000±" in text and "run: t =" not in text
    # redrawn at most every BAR_EVERY s (and when a phase starts), not at each of the 250 boundaries
    assert text.count("\r") <= 20.0 / P.BAR_EVERY + 4


def test_a_terminal_of_zero_columns_gets_lines():
    term = Terminal(0)
    assert P.terminal_columns(term.stream) == 0
    clock = Clock()
    d = P.Progress(POLICY, stream=term.stream, clock=clock)
    assert d.bar is None
    feed(d, clock, 40.0)
    text = term.text()
    assert "\r\n" in text and text.count("run: t =") == 3   # shear, production, 30 s later


def test_a_callers_say_gets_the_lines_even_on_a_terminal():
    term = Terminal(80)
    lines = []
    clock = Clock()
    d = P.Progress(POLICY, say=lines.append, stream=term.stream, clock=clock)
    assert d.bar is None
    feed(d, clock, 10.0)
    assert term.text() == ""
    assert len(lines) == 2 and "production" in lines[1]
