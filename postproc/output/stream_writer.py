"""Fixed-period stream: the commanded position every Ts over the whole program.

Samples are taken at t_k = k Ts, k = 0 .. ceil(T / Ts), from the plan's exact
evaluation (``Timeline.sample``): rapids, cuts and pauses (a dwell is samples at rest);
the last sample lies at or just after the end, at rest.  Positions are in mm, in
program (work) coordinates, whatever the program's units; time in s.

Formats
-------
csv : header ``t,x,y,z`` then the optional columns, one row per sample; positions with
      15 significant digits, derivatives with 12, t with 12, the line as an integer.
npy : a structured array with the same field names (float64, ``line`` int64); the
      header is written first (the sample count is known from the duration), then the
      samples chunk by chunk.
hal : what LinuxCNC's ``halstreamer`` reads for ``loadrt streamer cfg=fff``: one line
      per period, ``X Y Z`` separated by blanks (pins ``streamer.N.pin.0`` .. ``2``),
      15 significant digits, in the machine's units (``mm_per_unit``: 25.4 for an inch
      machine), after ``#`` comment lines (halstreamer skips them) that say so.  No
      time column and no optional columns: the streamer plays one line per period.

Optional columns (``columns``): "velocity" -> vx,vy,vz (mm/s), "acceleration" ->
ax,ay,az (mm/s^2), "jerk" -> jx,jy,jz (mm/s^3), "line" -> the source line being executed
(for a pause, the line of the block that holds the machine; 0 before the first).

A program with "opaque" blocks cannot be streamed: their motion cannot be known from the
program (probing, G38.x, stops where the probe touches the workpiece; so do the feed
moves that start there, and G88's manual retract).  The reader turns canned cycles,
G28/G30, G53, G92 and G10 into plain moves from a known state, so they stream.
:func:`write_stream` refuses naming the first opaque line.
"""

from __future__ import annotations

from typing import BinaryIO

import numpy as np

from ..errors import InputError

COLUMN_GROUPS = {
    "velocity": ("vx", "vy", "vz"),
    "acceleration": ("ax", "ay", "az"),
    "jerk": ("jx", "jy", "jz"),
    "line": ("line",),
}
_ORDER = ("velocity", "acceleration", "jerk", "line")


def parse_columns(text: str | None) -> tuple[str, ...]:
    """"velocity,jerk" -> ("velocity", "jerk"); also accepts "all" and ""."""
    if not text:
        return ()
    names = [c.strip().lower() for c in text.split(",") if c.strip()]
    bad = [c for c in names if c not in COLUMN_GROUPS and c != "all"]
    if bad:
        raise ValueError(f"unknown stream column {bad[0]!r} (choose from {', '.join(_ORDER)}, or all)")
    return _ORDER if "all" in names else tuple(c for c in _ORDER if c in names)


def field_names(columns=()) -> tuple[str, ...]:
    names = ["t", "x", "y", "z"]
    for c in _ORDER:
        if c in columns:
            names.extend(COLUMN_GROUPS[c])
    return tuple(names)


def stream_dtype(columns=()) -> np.dtype:
    return np.dtype([(n, "<i8" if n == "line" else "<f8") for n in field_names(columns)])


def check_streamable(program) -> None:
    """Raise InputError at the first opaque block of ``program`` (a
    :class:`jerkpost.postproc.gcode.program.Program`): its motion cannot be sampled."""
    for b in program.opaque:
        cause = b.reason or "probing stops where the probe touches the workpiece"
        raise InputError(
            b.source.file,
            b.source.line,
            f"cannot write a stream: the motion of '{b.source.text.strip()}' cannot be known "
            f"from the program ({cause}); write G-code instead",
        )


def _derivatives_needed(columns) -> int:
    return max([0] + [i + 1 for i, c in enumerate(("velocity", "acceleration", "jerk")) if c in columns])


def iter_records(job, columns=(), period: float | None = None, monitor=None):
    """Structured arrays of ``stream_dtype(columns)``, one per chunk, in time order.
    ``monitor`` (a :class:`jerkpost.postproc.verify.self_check.ClockCheck`) is given the
    positions of every chunk, as one run, before the chunk is yielded."""
    period = job.options.period if period is None else period
    dt = stream_dtype(columns)
    nder = _derivatives_needed(columns)
    want_line = "line" in columns
    k0 = 0
    if monitor is not None:
        monitor.begin(0.0)
    for smp in job.timeline.chunks(period, derivatives=nder, lines=want_line):
        if monitor is not None:
            monitor.add(smp.position)
        n = smp.t.size
        rec = np.empty(n, dtype=dt)
        rec["t"] = (np.arange(k0, k0 + n, dtype=np.float64)) * period
        k0 += n
        for i, ax in enumerate("xyz"):
            rec[ax] = smp.position[:, i]
        groups = (("velocity", "v", smp.velocity), ("acceleration", "a", smp.acceleration), ("jerk", "j", smp.jerk))
        for name, letter, arr in groups:
            if name in columns:
                for i, ax in enumerate("xyz"):
                    rec[letter + ax] = arr[:, i]
        if want_line:
            rec["line"] = smp.line
        yield rec
    if monitor is not None:
        monitor.end()


def _csv_row_format(columns) -> str:
    fmts = []
    for n in field_names(columns):
        if n == "t":
            fmts.append("%.12g")
        elif n in ("x", "y", "z"):
            fmts.append("%.15g")
        elif n == "line":
            fmts.append("%d")
        else:
            fmts.append("%.12g")
    return ",".join(fmts) + "\n"


# --- hal: LinuxCNC halstreamer input ---------------------------------------------------
#: pins of ``loadrt streamer cfg=fff``, in the column order of a hal stream
HAL_CFG = "fff"


def hal_header(total: int, period: float, units: str) -> str:
    """The comment lines at the top of a hal stream (halstreamer skips lines that start
    with ``#``)."""
    return (
        f"# jerkpost stream for LinuxCNC halstreamer: loadrt streamer depth=N cfg={HAL_CFG}\n"
        f"# columns: X Y Z -> streamer.N.pin.0 pin.1 pin.2, in {units}\n"
        f"# one line per {period:.9g} s (addf streamer.N to a thread of that period), {total} lines\n"
    )


def write_hal_stream(job, out: BinaryIO, period: float | None = None, mm_per_unit: float = 1.0,
                     units: str = "mm", monitor=None) -> int:
    """Write the stream of ``job`` for halstreamer (module docstring) to the binary file
    ``out``, positions divided by ``mm_per_unit``; returns the line count.  ``monitor``
    (a :class:`jerkpost.postproc.verify.self_check.ClockCheck`) is given the positions of
    every chunk (in mm), as one run, before they are written."""
    check_streamable(job.program)
    period = job.options.period if period is None else period
    total = job.timeline.n_samples(period)
    out.write(hal_header(total, period, units).encode("ascii"))
    row = " ".join(["%.15g"] * 3) + "\n"
    written = 0
    if monitor is not None:
        monitor.begin(0.0)
    for smp in job.timeline.chunks(period):
        if monitor is not None:
            monitor.add(smp.position)
        pos = smp.position / mm_per_unit + 0.0  # + 0.0: no "-0"
        out.write(((row * pos.shape[0]) % tuple(pos.ravel().tolist())).encode("ascii"))
        written += pos.shape[0]
    if monitor is not None:
        monitor.end()
    if written != total:
        raise RuntimeError(f"stream wrote {written} samples, expected {total}")
    return written
# --- end hal ---------------------------------------------------------------------------


def write_stream(job, out: BinaryIO, fmt: str = "csv", columns=(), period: float | None = None,
                 monitor=None) -> int:
    """Write the stream of ``job`` to the binary file ``out``; returns the sample count.
    ``monitor``: see :func:`iter_records`."""
    check_streamable(job.program)
    period = job.options.period if period is None else period
    if fmt not in ("csv", "npy"):
        raise ValueError(f"stream format must be csv or npy (hal: write_hal_stream), not {fmt!r}")
    total = job.timeline.n_samples(period)
    dt = stream_dtype(columns)
    if fmt == "npy":
        header = {"descr": np.lib.format.dtype_to_descr(dt), "fortran_order": False, "shape": (total,)}
        np.lib.format.write_array_header_1_0(out, header)
    else:
        out.write((",".join(field_names(columns)) + "\n").encode("ascii"))
        row = _csv_row_format(columns)
    written = 0
    for rec in iter_records(job, columns, period, monitor):
        if fmt == "npy":
            out.write(rec.tobytes())
        else:
            # + 0.0 turns -0.0 into 0.0 so that equal states print equally
            flat = np.column_stack([rec[n].astype(np.float64) for n in dt.names]) + 0.0
            out.write(((row * rec.size) % tuple(flat.ravel().tolist())).encode("ascii"))
        written += rec.size
    if written != total:
        raise RuntimeError(f"stream wrote {written} samples, expected {total}")
    return written
