"""The progress of a DEM run while LAMMPS works: the one display of ``dem run``, ``validate``,
a sweep's scenes and a cluster task's job log.

The runner hands it the state at each segment boundary (phase, simulated time, the running s/p
and its standard error, the start of production).  On a terminal (stderr a tty with at least
one column) it is a bar, redrawn at most every :data:`BAR_EVERY` seconds; anywhere else (a
file, a pipe, a job log, a terminal of zero columns, or a caller's own ``say``) it is one line
when a phase starts, one when the first estimate of s/p is there, and then one every
:data:`LINE_EVERY` seconds: the phase, the simulated time, the production so far, s/p ± its
standard error against the target, and the time left when the target is in reach before the
production limit.
"""

from __future__ import annotations

import math
import os
import sys
import time

#: Seconds between two progress lines (a phase that starts gets its line at once).
LINE_EVERY = 30.0
#: Seconds between two redraws of the bar.
BAR_EVERY = 0.5

PHASE_WORDS = {"prep": "compacting", "shear": "shearing to steady state", "prod": "production"}


def terminal_columns(stream=None) -> int:
    """The columns of the terminal ``stream`` (default stderr) writes to; 0 when it is none."""
    stream = sys.stderr if stream is None else stream
    try:
        if not stream.isatty():
            return 0
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


def production_limit(plan) -> float:
    """The production time limit of a run's plan (SS: max_strain/gamma_dot or max_time)."""
    return float(plan.max_time if hasattr(plan, "max_time") else plan.dem.max_time)


def production_needed(duration: float, sp: float, se: float, target_se: float) -> float:
    """The production length at which the relative error of s/p reaches ``target_se``, from its
    error ``se`` after ``duration`` (the error falls as the inverse square root of the length);
    nan without a usable estimate."""
    if not (duration > 0 and math.isfinite(sp) and sp != 0 and math.isfinite(se) and se > 0):
        return math.nan
    return duration * (se / (target_se * abs(sp))) ** 2


def _seconds(s: float) -> str:
    s = max(0.0, s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        m, sec = divmod(round(s), 60)
        return f"{m} min {sec:02d} s"
    return f"{s / 3600:.1f} h"


class Progress:
    """The progress display of one DEM run (see the module's text); :meth:`update` at each
    segment boundary, :meth:`close` at the end.  ``say``: a callable that takes each line (the
    caller's own output; never a bar); without it the lines, or the bar on a terminal, go to
    stderr.  A display problem never stops the run."""

    def __init__(self, policy, say=None, *, stream=None, clock=time.monotonic, every: float = LINE_EVERY):
        self.policy, self.clock, self.every = policy, clock, every
        self.stream = sys.stderr if stream is None else stream
        self.target = float(policy.plan.dem.target_se)
        self.limit = production_limit(policy.plan)
        self.say = say if say is not None else self._print
        self.bar = None if say is not None or terminal_columns(self.stream) <= 0 else self._make_bar()
        self.t0 = clock()
        self.first = None          # (wall, simulated time) of the first update: the speed of the run
        self.last_line = -math.inf
        self.last_draw = -math.inf
        self.phase = None
        self.estimated = False     # whether a line has shown an estimate of s/p yet

    def _print(self, line: str) -> None:
        print(line, file=self.stream, flush=True)

    def _make_bar(self):
        try:
            from tqdm import tqdm
        except ImportError:  # pragma: no cover - tqdm comes with the dem extra
            return None
        unit = self.policy.unit
        return tqdm(total=round(self.policy.horizon, 2), unit=unit, file=self.stream, dynamic_ncols=True,
                    mininterval=BAR_EVERY, bar_format="{desc} {percentage:3.0f}%|{bar}| " + unit
                    + "={n:.2f}/{total:.1f} [{elapsed}<{remaining}] {postfix}")

    # ------------------------------------------------------------------ the estimate
    def estimate(self, t_now: float, sp: float, se: float, t_prod0) -> dict:
        """What a progress line says: production so far, s/p and its error, the production the
        target needs, whether it is in reach, the wall seconds left (nan when unknown)."""
        wall = self.clock()
        if self.first is None:
            self.first = (wall, t_now)
        w0, s0 = self.first
        rate = (t_now - s0) / (wall - w0) if wall > w0 and t_now > s0 else math.nan  # time units per s
        dur = t_now - t_prod0 if t_prod0 is not None else math.nan
        need = production_needed(dur, sp, se, self.target)
        reach = math.isfinite(need) and need <= self.limit
        end = need if reach else self.limit
        left = max(0.0, end - dur) / rate if math.isfinite(dur) and math.isfinite(rate) and rate > 0 else math.nan
        return {"wall": wall, "dur": dur, "sp": sp, "se": se, "need": need, "reach": reach, "left": left}

    def line(self, phase: str, t_now: float, e: dict) -> str:
        """One progress line."""
        parts = [f"run: t = {t_now:.1f}, {PHASE_WORDS.get(phase, phase)}"]
        if phase == "prod" and math.isfinite(e["dur"]):
            parts[0] += f" {e['dur']:.1f} of at most {self.limit:g}"
        if math.isfinite(e["sp"]) and math.isfinite(e["se"]):
            parts.append(f"s/p = {e['sp']:.4f} ± {e['se']:.4f} ({100 * e['se'] / abs(e['sp']):.1f} %, "
                         f"target {100 * self.target:g} %)")
            if e["reach"] and math.isfinite(e["left"]):
                parts.append(f"about {_seconds(e['left'])} left")
            elif math.isfinite(e["need"]) and not e["reach"]:
                parts.append("the target is out of reach before the production limit"
                             + (f" ({_seconds(e['left'])} left)" if math.isfinite(e["left"]) else ""))
        return ", ".join(parts) + f" [{_seconds(e['wall'] - self.t0)}]"

    # ------------------------------------------------------------------ the display
    def update(self, phase: str, t_now: float, sp: float, se: float, t_prod0=None) -> None:
        """The state at a segment boundary; shown as a line or on the bar when it is time."""
        try:
            e = self.estimate(t_now, sp, se, t_prod0)
            if self.bar is not None:
                if e["wall"] - self.last_draw >= BAR_EVERY or phase != self.phase:
                    self._draw(phase, t_now, e)
                    self.last_draw = e["wall"]
            else:
                first = math.isfinite(se) and not self.estimated
                if phase != self.phase or first or e["wall"] - self.last_line >= self.every:
                    self.say(self.line(phase, t_now, e))
                    self.last_line = e["wall"]
                    self.estimated = self.estimated or math.isfinite(se)
            self.phase = phase
        except Exception:  # noqa: BLE001 - the display is cosmetic
            pass

    def _draw(self, phase, t_now, e):
        bar, policy = self.bar, self.policy
        post = ""
        if math.isfinite(e["sp"]) and math.isfinite(e["se"]):
            post = f"s/p={e['sp']:.4f}±{e['se']:.4f}"
            if math.isfinite(e["left"]):
                post += f" left≈{e['left']:.0f}s"
            if math.isfinite(e["need"]):
                bar.total = round(policy.in_units(t_now - e["dur"] + min(e["need"], self.limit)), 2)
        # tqdm drops a total that n has passed (and '{total:.1f}' then fails): keep total ahead
        n = policy.in_units(t_now)
        bar.total = max(bar.total, round(n, 2) + 0.01)
        bar.n = round(min(n, bar.total), 2)
        bar.set_description_str(phase, refresh=False)
        bar.set_postfix_str(post, refresh=False)
        bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            try:
                self.bar.close()
            except Exception:  # noqa: BLE001 - the display is cosmetic
                pass
