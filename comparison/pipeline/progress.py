"""Progress of a DEM run while LAMMPS works, read from its run folder (walls.dat, state.json).

dem's own tqdm bar can raise once the time passes its estimated total (tqdm then sets total to
None and the bar format needs a number), which stops the run; so the pipeline shows its own
progress: a line every :attr:`RunMonitor.EVERY` seconds with the phase, the simulated time and
the production so far.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path


class RunMonitor:
    """Prints the DEM run's progress every few seconds: phase, simulated time, s/p so far."""

    EVERY = 10.0

    def __init__(self, folder: Path, scene, say):
        self.folder, self.scene, self.say = folder, scene, say
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self.t0 = time.monotonic()

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)

    def _last_time(self):
        f = self.folder / "walls.dat"
        try:
            with f.open("rb") as fh:
                fh.seek(0, os.SEEK_END)
                fh.seek(max(0, fh.tell() - 4096))
                lines = fh.read().decode(errors="replace").splitlines()
        except OSError:
            return None
        for line in reversed(lines[1:]):
            parts = line.split()
            if len(parts) >= 2 and not line.startswith("#"):
                try:
                    return float(parts[1])
                except ValueError:
                    continue
        return None

    def _loop(self):
        while not self._stop.wait(self.EVERY):
            t = self._last_time()
            if t is None:
                continue
            try:
                state = json.loads((self.folder / "state.json").read_text())
            except (OSError, ValueError):
                state = {}
            t_prod = state.get("t_prod_begin")
            if t_prod is not None:
                where = f"production {t - t_prod:.1f} of at most {self.scene.dem.max_time:g}"
            elif state.get("t_shear_begin") is not None:
                where = "shearing to steady state"
            else:
                where = "compacting"
            self.say(f"      run: t = {t:.1f} d (rho/p)^1/2, {where} ({time.monotonic() - self.t0:.0f} s)")
