"""From dumps (or a run folder) to :class:`~comparison.measure.profiles.Profiles`.

:class:`Extraction` follows MDAnalysis's ``AnalysisBase``: every parameter and every file
header is checked in ``__init__``; :meth:`Extraction.run` reads the frames; ``results`` raises
:class:`~theory.kit.errors.NotComputedError` until then.
"""

from __future__ import annotations

import logging
import math
import time as _time
from pathlib import Path

import numpy as np

from comparison.measure.profiles import AXES, ProfileAccumulator, Profiles, check_axes
from comparison.measure.reader import READERS, check_contact_header, count_frames, iter_contacts
from comparison.measure.slabs import make_edges
from dem.runfolder import RunFolder, read_chunks
from theory.kit.errors import DumpError, NotComputedError, ParameterError
from theory.kit.numfmt import call_repr

log = logging.getLogger(__name__)

DEFAULT_BIN_FRACTION = 0.25   # default bin width, in diameters
#: The flowing spheres of dem's runs (dem/bb/deck.py: flow type 1, wall spheres types 2 and 3).
RUN_FLOW_TYPES = (1,)
MAX_BLOCKS = 256     # automatic block length: frames / MAX_BLOCKS, at least one frame
#: Fewest bins across the extent binned (a run's wall gap, a bare dump's box): the core of the
#: profiles, a bin width inside each wall, then holds at least two bins.
MIN_GAP_BINS = 4


def check_bin_width(bin_width, extent, what: str, name: str = "--bin-width") -> None:
    """Refuse, before any binning, a bin width that leaves fewer than MIN_GAP_BINS bins across
    ``extent`` d (``what`` names it: "the wall gap of run R"); None (the default width) passes."""
    if bin_width is not None and extent and bin_width > extent / MIN_GAP_BINS:
        raise ParameterError(name, bin_width, f"must be at most {extent / MIN_GAP_BINS:.4g} d, 1/{MIN_GAP_BINS} "
                             f"of {what} ({extent:.4g} d), so that the profiles' core holds two bins or more")


def check_bb_run(rf, what: str) -> None:
    """Refuse a run folder that is not of case BB: ``what`` (a command, the extraction) bins the
    gap between two bumpy walls, which an SS run (a periodic box) does not have."""
    if rf.scene.case != "BB":
        raise ParameterError("RUN_DIR", str(rf.path), f"is a run of case {rf.scene.case} (homogeneous simple shear "
                             f"in a periodic box); {what} needs a BB run (two bumpy walls); SS runs go to "
                             "shearband calibrate")


def check_run_bins(rf, bin_width, name: str = "--bin-width") -> None:
    """:func:`check_bin_width` against a run folder's wall gap (centre plane to centre plane)."""
    yb, yt = rf.y_walls
    if yb is not None and yt is not None:
        check_bin_width(bin_width, yt - yb, f"the wall gap of {rf.path.name}", name)


class Extraction:
    """Bin LAMMPS dumps into profiles across the gap.

    dumps:        one or more per-atom dumps, in time order (a frame repeated at a file
                  boundary, as after a restart, is used once)
    contacts:     matching contact dumps (``dump local``, same steps), or None for no stress
    bin_width:    slab width; default a quarter of the flowing spheres' mean diameter
    edges:        explicit bin edges (overrides bin_width); else the first frame's box along
                  ``axis``, widened by the largest radius, with an edge at 0 (as the run
                  folders' ``bin/1d y 0.0 width``, so bins match chunks.dat)
    start_step, stop_step: frames outside [start, stop] are skipped
    dt, diameter, density: what a bare dump lacks (see :class:`~comparison.measure.reader.LammpsDump`)
    reader:       "mdanalysis" (MDAnalysis's DumpReader, the default) or "numpy" (the same
                  frames, several times faster; see :class:`~comparison.measure.reader.FastDump`)
    flow_types:   atom types of the flowing spheres; None (the default): every type of the first
                  frame (a bare dump has no walls); ``Profiles.settings["flow_types"]`` says which
    """

    def __init__(self, dumps, *, contacts=None, bin_width=None, axis="y", flow="x", edges=None,
                 block_frames=None, mean_window=None, flow_types=None, dt=None, diameter=None, density=None,
                 start_step=None, stop_step=None, meta=None, reader="mdanalysis", chunk_edges=None):
        if isinstance(dumps, (str, Path)):
            dumps = [dumps]
        if not dumps:
            raise ParameterError("dumps", None, "give at least one dump file")
        check_axes(axis, flow)
        if bin_width is not None and not (isinstance(bin_width, (int, float)) and math.isfinite(bin_width)
                                          and bin_width > 0):
            raise ParameterError("bin_width", bin_width, "must be a finite number > 0")
        if block_frames is not None and not (isinstance(block_frames, int) and block_frames >= 1):
            raise ParameterError("block_frames", block_frames, "must be an integer >= 1")
        if mean_window is not None and not (isinstance(mean_window, int) and mean_window >= 1):
            raise ParameterError("mean_window", mean_window, "must be an integer >= 1")
        if reader not in READERS:
            raise ParameterError("reader", reader, f"must be one of {', '.join(READERS)}")
        self.reader = reader
        self.dumps = [READERS[reader](p, dt=dt, diameter=diameter, density=density) for p in dumps]
        if edges is None:
            lo, hi = self.dumps[0].bounds[AXES[axis]]
            check_bin_width(bin_width, hi - lo, f"the box along {axis} of {self.dumps[0].path.name}", "bin_width")
        if contacts is not None:
            if isinstance(contacts, (str, Path)):
                contacts = [contacts]
            for c in contacts:
                if not Path(c).is_file():
                    raise ParameterError("contacts", str(c), "file not found")
                check_contact_header(Path(c))
            contacts = [Path(c) for c in contacts]
        self.contacts = contacts
        self.bin_width = bin_width
        self.axis, self.flow = axis, flow
        self.edges = None if edges is None else np.asarray(edges, dtype=float)
        self.block_frames = block_frames
        self.mean_window = mean_window
        self.chunk_edges = chunk_edges
        self.flow_types = None if flow_types is None else tuple(int(t) for t in flow_types)
        self.start_step, self.stop_step = start_step, stop_step
        self.meta = dict(meta or {})
        self._results = None
        self.timing = None

    def __repr__(self):
        return call_repr("Extraction", dumps=[str(d.path) for d in self.dumps], bin_width=self.bin_width,
                         axis=self.axis, block_frames=self.block_frames)

    @property
    def results(self) -> Profiles:
        if self._results is None:
            raise NotComputedError("Extraction.results", "call run() first")
        return self._results

    # ------------------------------------------------------------------ frames
    def _frames(self):
        last = None
        for dump in self.dumps:
            for fr in dump:
                if last is not None and fr.step <= last[0]:
                    if fr.step == last[0]:
                        continue  # the first frame of a continued run repeats the last one
                    raise DumpError(dump.path, fr.index, f"steps go backwards ({last[0]} then {fr.step}): "
                                    "give the dumps in time order", fr.step)
                last = (fr.step, dump.path)
                if self.start_step is not None and fr.step < self.start_step:
                    continue
                if self.stop_step is not None and fr.step > self.stop_step:
                    continue
                yield dump.path, fr

    def _contact_frames(self):
        last = None
        for path in self.contacts:
            for c in iter_contacts(path):
                if last is not None and c.step == last:
                    continue
                last = c.step
                yield path, c

    def run(self) -> "Extraction":
        t0 = _time.perf_counter()
        acc = None
        citer = self._contact_frames() if self.contacts else None
        pending = None
        n_pf = 0
        last_step = None
        for path, fr in self._frames():
            if acc is None:
                acc = self._accumulator(fr)
            cf = None
            if citer is not None:
                while pending is None or pending[1].step < fr.step:
                    pending = next(citer, None)
                    if pending is None:
                        raise DumpError(self.contacts[-1], None, f"has no contact frame at step {fr.step} "
                                        "(the contact dump must be written at the dump's steps)")
                if pending[1].step != fr.step:
                    raise DumpError(pending[0], pending[1].index, f"has no contact frame at step {fr.step} "
                                    f"(next is step {pending[1].step})", pending[1].step)
                cf = pending[1]
            try:
                acc.add_frame(fr, cf)
            except ParameterError as exc:       # what the data, not the caller, got wrong
                raise DumpError(path, fr.index, str(exc), fr.step) from None
            n_pf += fr.n_atoms
            last_step = fr.step
        if acc is None:
            raise ParameterError("frames", 0, "no frames in the chosen step range")
        acc.finish(last_step)
        meta = {"sources": [str(d.path) for d in self.dumps],
                "contacts": [str(c) for c in self.contacts] if self.contacts else [],
                "dt": self.dumps[0].dt, **self.meta}
        self._results = acc.result(**meta)
        elapsed = _time.perf_counter() - t0
        self.timing = {"seconds": elapsed, "particle_frames": n_pf,
                       "particle_frames_per_second": n_pf / elapsed if elapsed > 0 else math.inf}
        log.info("extracted %d particle-frames in %.2f s (%.3g per second)", n_pf, elapsed,
                 self.timing["particle_frames_per_second"])
        return self

    def _accumulator(self, fr) -> ProfileAccumulator:
        a = AXES[self.axis]
        if self.flow_types is None:
            self.flow_types = tuple(sorted(set(fr.types.tolist())))
        flow = np.isin(fr.types, self.flow_types)
        if not flow.any():
            raise ParameterError("flow_types", list(self.flow_types), f"no atom of these types in the first frame "
                                 f"(types present: {sorted(set(fr.types.tolist()))})")
        if self.edges is not None:
            edges = self.edges
        else:
            w = self.bin_width
            if w is None:
                w = DEFAULT_BIN_FRACTION * 2.0 * float(np.mean(fr.radius[flow]))
            rmax = float(fr.radius.max())
            edges = make_edges(fr.lo[a] - rmax, fr.hi[a] + rmax, w, origin=0.0)
        area = float(np.prod(np.delete(fr.length, a)))
        bf = self.block_frames
        if bf is None:
            n = sum(count_frames(d.path) for d in self.dumps)
            bf = max(1, math.ceil(n / MAX_BLOCKS))
        self.block_frames_used = bf
        return ProfileAccumulator(edges, area, axis=self.axis, flow=self.flow, flow_types=self.flow_types,
                                  block_frames=bf, mean_window=self.mean_window, chunk_edges=self.chunk_edges)


def extract(dumps, **kwargs) -> Profiles:
    """Shortcut: ``Extraction(dumps, **kwargs).run().results``."""
    return Extraction(dumps, **kwargs).run().results


def extract_run(run, **kwargs) -> Profiles:
    """Profiles of a finished run folder; its scene and summary supply what the dump lacks."""

    rf = run if isinstance(run, RunFolder) else RunFolder.open(run)
    check_bb_run(rf, "the extraction")
    check_run_bins(rf, kwargs.get("bin_width"), "bin_width")
    kwargs.setdefault("dt", rf.dt)
    kwargs.setdefault("flow_types", RUN_FLOW_TYPES)
    kwargs.setdefault("diameter", 1.0)
    kwargs.setdefault("density", 1.0)
    if rf.contacts is not None:
        kwargs.setdefault("contacts", rf.contacts)
    if rf.chunks is not None and "chunk_edges" not in kwargs:
        coord = read_chunks(rf.chunks)["coord"]
        if len(coord) > 1:
            wc = float(np.median(np.diff(coord)))
            kwargs["chunk_edges"] = np.append(coord - wc / 2, coord[-1] + wc / 2)
    if rf.t_steady is not None and rf.dt and "start_step" not in kwargs:
        kwargs["start_step"] = int(math.ceil(rf.t_steady / rf.dt - 1e-9))
    meta = kwargs.pop("meta", {})
    meta = {"run": str(rf.path), "scene_hash": rf.scene.hash, **meta}
    return Extraction(rf.dump, meta=meta, **kwargs).run().results
