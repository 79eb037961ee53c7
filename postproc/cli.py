"""The ``jerkpost`` command line: a thin layer over :func:`jerkpost.postproc.api.retime`.

    jerkpost IN -o OUT [limits] [--machine PROFILE] [--report R.json] [--plot P.png] [--jobs N] ...
    jerkpost IN... --out-dir DIR [--jobs N] ...
    jerkpost verify STREAM ...
    jerkpost filter IN --machine machine.ini      (LinuxCNC's [FILTER] program)

The output format follows OUT's suffix (.nc .ngc .gcode .tap: G-code; .csv, .npy: a
stream) unless --format says otherwise (``--format hal``: LinuxCNC's halstreamer).
``--machine`` takes a TOML profile, a bundled profile's name or a LinuxCNC machine INI
file, whose [EMCMOT] SERVO_PERIOD is then the default ``--period``.  Exit status: 0
success, 2 bad input or usage (message ``FILE:LINE: ...`` on stderr), 1 internal error (a
bug: short message, the traceback with --debug) or an output that could not be written (a
full disk, a folder that disappeared, a worker process that died: one line), 130 / 143
interrupted by SIGINT / SIGTERM.  Every output is written to a temporary file in the
target's folder and renamed into place once all of them are complete and the motion they
carry has passed the self-check (``verify/self_check.py``), so a failure leaves nothing
behind and an existing OUT untouched (``output/commit.py``).
"""

from __future__ import annotations

import json
import math
import os
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import click

from jerkpost.planner.errors import JerkpostError, LimitError

from . import collector, interrupts
from .errors import InputError
from .output.commit import OutputError, OutputSet, make_folder, prepare_folders
from .units import MM_PER_INCH
from .verify.check import DEFAULT_ALLOWANCE
from .verify.self_check import SelfCheckFailure
from .workers import WorkerDied

GCODE_SUFFIXES = (".nc", ".ngc", ".gcode", ".tap")
FORMATS = ("gcode", "csv", "npy", "hal")
#: file name ending of each stream format in batch mode (a .hal file is a HAL command file)
_BATCH_EXT = {"csv": ".csv", "npy": ".npy", "hal": ".txt"}
_SUFFIX_FORMAT = {**{s: "gcode" for s in GCODE_SUFFIXES}, ".csv": "csv", ".npy": "npy"}
_LIMIT_OPTIONS = [
    (f"--{q[0]}{ax}", q, k, unit)
    for q, unit in (("jerk", "mm/s^3"), ("acceleration", "mm/s^2"), ("velocity", "mm/s"))
    for k, ax in enumerate("xyz")
]


class UsageProblem(Exception):
    """A bad combination of options (exit 2, like click's usage errors)."""


# ----------------------------------------------------------------------------------
# the job, shared by single and batch mode
# ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunSettings:
    overrides: dict
    machine: str | None
    tolerance: float | None
    #: None: the machine INI's servo period, else DEFAULT_PERIOD
    period: float | None
    planner: str
    chord_error: float | None
    fmt: str | None
    mode: str
    columns: tuple
    quiet: bool
    progress: bool
    #: worker processes for one input's segments (batch mode: 1, the files run in parallel)
    jobs: int = 1
    # --- reader options (--subroutine-path, --var-file, --start): a gcode.reader.ReadOptions
    reader: object = None


def format_for(out: str, fmt: str | None) -> str:
    if fmt:
        return fmt
    if out == "-":
        return "gcode"
    suffix = Path(out).suffix.lower()
    if suffix not in _SUFFIX_FORMAT:
        raise UsageProblem(
            f"cannot tell the output format from {out!r}: use a suffix "
            f"({', '.join(GCODE_SUFFIXES)}, .csv, .npy) or --format"
        )
    return _SUFFIX_FORMAT[suffix]


def _same_file(a: str, b: str) -> bool:
    if a == "-" or b == "-":
        return False
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


# --- machine: TOML profile or LinuxCNC INI, limits, default period ---------------------
@dataclass(frozen=True)
class Machine:
    """What ``--machine`` and the limit options resolve to: the profile (None without
    ``--machine``), the limits in mm and s, and the period (``--period``, else the
    profile's servo period, else the default)."""

    profile: object
    limits: object
    period: float

    @property
    def name(self) -> str | None:
        return self.profile.name if self.profile is not None else None

    @property
    def path_caps(self):
        """The profile's caps along the path (a LinuxCNC INI's [TRAJ] MAX_LINEAR_*)."""
        from .machine_profile import PathCaps

        return self.profile.path_caps if self.profile is not None else PathCaps()


def load_machine(machine: str | None):
    """The :class:`MachineProfile` named by ``--machine`` (None: none given)."""
    from .machine_profile import load_profile, resolve_profile_path

    return load_profile(resolve_profile_path(machine)) if machine else None


def resolve_machine(machine: str | None, overrides: dict, period: float | None = None,
                    require: bool = False) -> Machine:
    """The :class:`Machine` of ``--machine`` and the per-axis options
    (``overrides[(quantity, axis)]``, which win).  ``require``: no limit at all is an
    error (``jerkpost verify``)."""
    from .api import DEFAULT_PERIOD
    from .machine_profile import merge_limits

    profile = load_machine(machine)
    if require and profile is None and not overrides:
        raise InputError("limits", None, "no limits given: use --jx/--jy/--jz (and --ax.., --vx..) or --machine")
    try:
        limits = merge_limits(profile, overrides)
    except LimitError as e:
        where = profile.path if profile else "limits"
        raise InputError(where, None, str(e)) from None
    if period is None:
        period = profile.servo_period if profile is not None and profile.servo_period else DEFAULT_PERIOD
    return Machine(profile, limits, period)


# --- end machine -----------------------------------------------------------------------


def _overrides(limit_values: dict) -> dict:
    """The per-axis limit options that were given, keyed (quantity, axis index)."""
    out = {}
    for opt, q, k, _ in _LIMIT_OPTIONS:
        v = limit_values.get(opt[2:])
        if v is not None:
            out[(q, k)] = v
    return out


def _progress_callback(enabled: bool):
    if not enabled:
        return None, lambda: None
    state = {"bar": None, "done": 0}

    def cb(done, total):
        if state["bar"] is None:
            state["bar"] = click.progressbar(length=max(total, 1), label="planning", file=sys.stderr)
            state["bar"].__enter__()
        state["bar"].update(done - state["done"])
        state["done"] = done

    def close():
        if state["bar"] is not None:
            state["bar"].__exit__(None, None, None)

    return cb, close


def plan_job(in_path: str, settings: RunSettings, stream: bool = False, progress=None, freeze: bool = False):
    """Read and plan one program (``-`` = stdin) as the command line does: the
    :class:`jerkpost.postproc.api.JobResult`.  With ``stream`` a program that cannot be
    streamed is refused after reading, before any planning.  ``progress(done, total)``
    replaces the progress bar.  ``freeze``: the process plans this one program and ends
    (a single run, not a batch worker, which goes on to the next file): the objects
    that exist after the read are left out of every later collection
    (collector.paused)."""
    from .api import read_program_input, retime

    machine = resolve_machine(settings.machine, settings.overrides, settings.period)
    if machine.profile is not None and not settings.quiet:
        for w in machine.profile.warnings:
            click.echo(f"jerkpost: warning: {w}", err=True)
    encoding = "utf-8"
    if in_path == "-":
        from .gcode.reader import decode

        (program, encoding), name = decode(sys.stdin.buffer.read()), "<stdin>"
    else:
        if os.path.isdir(in_path):
            raise InputError(in_path, None, "is a directory, not a G-code program")
        if not os.path.isfile(in_path):
            raise InputError(in_path, None, "no such file")
        program, name = Path(in_path), None
    reader = machine_reader_options(machine.profile, settings.reader)
    with collector.paused(freeze=freeze):
        program = read_program_input(program, name, reader)
    if encoding != "utf-8":
        from .gcode.reader import with_encoding

        program = with_encoding(program, encoding)
    if stream:
        from .output.stream_writer import check_streamable

        check_streamable(program)
    elif settings.mode == "inverse-time":
        from .output.gcode_writer import check_resamplable

        check_resamplable(program)
    cb, close = (progress, lambda: None) if progress is not None else _progress_callback(settings.progress)
    try:
        return retime(
            program,
            machine.limits,
            tolerance=settings.tolerance,
            period=machine.period,
            planner=settings.planner,
            chord_error=settings.chord_error,
            name=name,
            machine=machine.name,
            progress=cb,
            jobs=settings.jobs,
            path_speed=machine.path_caps.velocity,
            path_acceleration=machine.path_caps.acceleration,
            path_jerk=machine.path_caps.jerk,
            reader_options=reader,
        )
    finally:
        close()


# --- writing: the self-check, then all outputs or none --------------------------------
def write_outputs(job, out_path: str, settings: RunSettings, report_path=None, plot_path=None) -> dict:
    """Write the outputs of a planned job, all or nothing, once the motion in them has
    passed the self-check (:func:`jerkpost.postproc.verify.self_check.gate`: else
    :class:`SelfCheckFailure` and nothing is written); returns the report dict, whose
    per-axis peaks are that check's."""
    from .output.report import build_report
    from .verify import self_check

    fmt = format_for(out_path, settings.fmt)
    with OutputSet() as outputs:
        check = self_check.gate(_write_main(job, out_path, fmt, settings, outputs), job)
        report = build_report(job, check)
        if report_path:
            from .output.report import write_report

            with outputs.writing(report_path, binary=False) as f:
                write_report(report, f)
        if plot_path:
            from .output.plot import write_plot

            with outputs.writing(plot_path, binary=True) as f:
                write_plot(job, f)
        outputs.commit()
    return report


def _write_main(job, out_path: str, fmt: str, settings: RunSettings, outputs: OutputSet):
    """The main output into its temporary file; returns the self-check of the motion it
    carries (the samples the writer produced; blocks-mode G-code: the plan at 1 kHz)."""
    from .verify import self_check

    if fmt == "gcode":
        from .output.gcode_writer import write_gcode

        if settings.mode == "blocks":
            result = self_check.check_plan(job)
            with outputs.writing(out_path, binary=False, encoding=job.program.encoding) as f:
                write_gcode(job, f, "blocks")
            return result
        monitor = self_check.for_job(job, job.options.period, "inverse-time G-code")
        with outputs.writing(out_path, binary=False, encoding=job.program.encoding) as f:
            write_gcode(job, f, settings.mode, monitor=monitor)
        return monitor.result()
    from .output.stream_writer import write_hal_stream, write_stream

    monitor = self_check.for_job(job, job.options.period, "stream")
    with outputs.writing(out_path, binary=True) as f:
        if fmt == "hal":  # LinuxCNC halstreamer, in the machine's units
            profile = load_machine(settings.machine)
            write_hal_stream(job, f, mm_per_unit=profile.mm_per_unit if profile else 1.0,
                             units=profile.units if profile else "mm", monitor=monitor)
        else:
            write_stream(job, f, fmt, settings.columns, monitor=monitor)
    return monitor.result()


def run_one(in_path: str, out_path: str, settings: RunSettings, report_path=None, plot_path=None,
            freeze: bool = False) -> dict:
    """Run one program and write its outputs; returns the report dict (``freeze``:
    :func:`plan_job`'s)."""
    fmt = format_for(out_path, settings.fmt)  # a usage error before any work
    named = [(p, what) for p, what in ((out_path, "output"), (report_path, "report"), (plot_path, "plot")) if p]
    for k, (p, what) in enumerate(named):
        if in_path != "-" and _same_file(in_path, p):
            raise UsageProblem(f"{what} {p!r} is the input file: refusing to overwrite it")
        for q, other in named[:k]:
            if p == q == "-" or _same_file(p, q):
                raise UsageProblem(f"the {what} and the {other} are the same file ({p!r}): one would replace the other")
    prepare_folders((out_path, report_path, plot_path))  # now: a folder removed later is a fault
    job = plan_job(in_path, settings, stream=fmt != "gcode", freeze=freeze)
    return write_outputs(job, out_path, settings, report_path, plot_path)
# --- end writing ------------------------------------------------------------------------


# ----------------------------------------------------------------------------------
# batch mode
# ----------------------------------------------------------------------------------
def _batch_output(in_path: str, out_dir: str, fmt: str | None) -> tuple[str, str]:
    p = Path(in_path)
    fmt = fmt or "gcode"
    if fmt == "gcode":
        ext = p.suffix if p.suffix.lower() in GCODE_SUFFIXES else ".ngc"
    else:
        ext = _BATCH_EXT[fmt]
    return str(Path(out_dir) / (p.stem + ext)), str(Path(out_dir) / (p.stem + ".json"))


# ----------------------------------------------------------------------------------
# click
# ----------------------------------------------------------------------------------
class _DefaultGroup(click.Group):
    """A group whose default command is ``run``: ``jerkpost IN -o OUT`` means
    ``jerkpost run IN -o OUT``."""

    def parse_args(self, ctx, args):
        if args and args[0] not in ("--help", "-h", "--version") and args[0] not in self.list_commands(ctx):
            args = ["run", *args]
        elif not args:
            args = ["run"]
        return super().parse_args(ctx, args)


@click.group(cls=_DefaultGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="jerkpost")
def main():
    """jerkpost: re-time G-code so every axis stays within its jerk limit.

    Run ``jerkpost run --help`` (or ``jerkpost IN -o OUT --help``) for the options.
    """


def _positive(ctx, param, value):
    if value is None:
        return None
    if not (math.isfinite(value) and value > 0):
        raise click.BadParameter(f"{value!r} must be a positive finite number")
    return value


def _period(ctx, param, value):
    """--period: positive, and no shorter than the self-check can check
    (:data:`jerkpost.postproc.api.MIN_PERIOD`)."""
    from .api import MIN_PERIOD

    value = _positive(ctx, param, value)
    if value is not None and value < MIN_PERIOD:
        raise click.BadParameter(f"{value!r} s is below {MIN_PERIOD:g} s, the shortest period jerkpost can check")
    return value


def _limit_opts(f):
    for opt, q, k, unit in reversed(_LIMIT_OPTIONS):
        f = click.option(opt, type=float, default=None, callback=_positive, help=f"{q} limit of axis {'XYZ'[k]} ({unit})")(f)
    return f


def _reader_opts(f):
    """The reader's LinuxCNC context: --subroutine-path, --var-file, --tool-table,
    --start (``jerkpost`` and ``jerkpost verify --program`` read a program alike)."""
    opts = [
        click.option("--subroutine-path", "subroutine_path", multiple=True, metavar="DIR",
                     type=click.Path(file_okay=False), help="folder searched for o<name> call subroutine files "
                     "(name.ngc) after the program's own folder; repeatable (LinuxCNC's SUBROUTINE_PATH)"),
        click.option("--var-file", "var_file", metavar="FILE", type=click.Path(dir_okay=False),
                     help="LinuxCNC parameter file (.var): work offsets, G28/G30 positions (mm)"),
        click.option("--tool-table", "tool_table", metavar="FILE", type=click.Path(dir_okay=False),
                     help="LinuxCNC tool table (.tbl): tool length offsets for G43 (mm)"),
        click.option("--start", "start", nargs=3, type=float, metavar="X Y Z", default=None,
                     help="machine position (mm) where the program starts (default: rs274's, X0 Y0 Z0)"),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


@main.command("run")
@click.argument("inputs", nargs=-1, metavar="IN...")
@click.option("-o", "--output", "output", metavar="OUT", help="output file ('-' = stdout)")
@click.option("--out-dir", metavar="DIR", help="batch: write each input's outputs into DIR")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="processes at work: one input's runs of moves are fitted and planned in parallel; with several "
                   "inputs, one file per process  [default: 2, or 1 on a single CPU]")
@_limit_opts
@click.option("--machine", metavar="PROFILE", help="machine profile: TOML file, a bundled name, or a LinuxCNC machine INI file")
@click.option("--tolerance", type=float, callback=_positive, help="path tolerance of the fitted curves (mm)")
@click.option("--period", type=float, default=None, callback=_period,
              help="interpolation period Ts (s)  [default: the INI's [EMCMOT] SERVO_PERIOD, else 0.001]")
@click.option("--format", "fmt", type=click.Choice(FORMATS),
              help="output format (default: from OUT's suffix); hal: LinuxCNC halstreamer input")
@click.option("--mode", type=click.Choice(("blocks", "inverse-time")), default="blocks", show_default=True, help="G-code output mode")
@click.option("--columns", default="", metavar="LIST", help="extra stream columns: velocity,acceleration,jerk,line or all")
@click.option("--planner", type=click.Choice(("auto", "exact", "robust")), default="auto", show_default=True,
              help="auto: the robust engine; exact: the paper's greedy engine (jerk limits only)")
@click.option("--chord-error", type=float, callback=_positive, help="bound on the chord error at the period (mm)")
@click.option("--report", "report_path", metavar="FILE.json", help="write the JSON report")
@click.option("--plot", "plot_path", metavar="FILE.png", help="write the plot (needs matplotlib)")
@click.option("--quiet", "-q", is_flag=True, help="no summary, no progress bar")
@click.option("--debug", is_flag=True, help="show tracebacks of internal errors")
@_reader_opts
@click.pass_context
def run_command(ctx, inputs, output, out_dir, jobs, machine, tolerance, period, fmt, mode, columns, planner,
                chord_error, report_path, plot_path, quiet, debug, subroutine_path, var_file, tool_table,
                start, **limit_values):
    """Re-time IN into OUT (or each IN into DIR with --out-dir)."""
    from .output.stream_writer import parse_columns

    if not inputs:
        raise click.UsageError("no input file given (IN, or - for stdin)")
    jobs = _jobs(jobs)
    try:
        cols = parse_columns(columns)
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="--columns") from None
    if fmt == "hal" and cols:
        raise click.UsageError("--columns is for csv/npy streams: a hal stream is X Y Z, one line per period")
    try:
        gcode_out = (fmt or (format_for(output, None) if output else "gcode")) == "gcode"
    except UsageProblem:
        gcode_out = False  # reported with the run
    if cols and gcode_out:
        raise click.UsageError("--columns is for csv/npy streams; the output here is G-code")
    settings = RunSettings(
        overrides=_overrides(limit_values), machine=machine, tolerance=tolerance, period=period, planner=planner,
        chord_error=chord_error, fmt=fmt, mode=mode, columns=cols, quiet=quiet,
        progress=(not quiet) and sys.stderr.isatty(), jobs=jobs,
        reader=_reader_options(subroutine_path, var_file, tool_table, start),
    )
    with interrupts.handled():
        ctx.exit(_dispatch(inputs, output, out_dir, settings, jobs, report_path, plot_path, debug))


def _dispatch(inputs, output, out_dir, settings, jobs, report_path, plot_path, debug) -> int:
    batch = out_dir is not None or len(inputs) > 1
    if batch:
        if output is not None:
            raise click.UsageError("-o is for one input; with several inputs use --out-dir DIR")
        if out_dir is None:
            raise click.UsageError("several inputs need --out-dir DIR")
        if report_path or plot_path:
            raise click.UsageError("--report/--plot are for one input; batch mode writes DIR/NAME.json reports")
        if "-" in inputs:
            raise click.UsageError("stdin (-) cannot be one of several inputs")
        return _run_batch(inputs, out_dir, settings, jobs, debug)
    if output is None:
        raise click.UsageError("missing -o OUT (or --out-dir DIR)")
    return _run_single(inputs[0], output, settings, report_path, plot_path, debug)


def machine_reader_options(profile, given):
    """The reader options of the command line, completed from a machine INI's
    ``[RS274NGC]``: its SUBROUTINE_PATH folders are searched after the ones given with
    --subroutine-path, and its PARAMETER_FILE is the parameter file unless --var-file
    gives one.  A machine's parameter file is in the machine's units; one that does not
    exist yet (LinuxCNC writes it on its first run) means the defaults, as in LinuxCNC."""
    from dataclasses import replace

    from .gcode.reader import ReadOptions

    if profile is None or not (profile.parameter_file or profile.subroutine_path):
        return given
    opts = given or ReadOptions()
    folders = tuple(opts.subroutine_path) + tuple(d for d in profile.subroutine_path if d not in opts.subroutine_path)
    opts = replace(opts, subroutine_path=folders)
    if opts.var_file is None and profile.parameter_file and os.path.isfile(profile.parameter_file):
        units = "inch" if abs(profile.mm_per_unit / MM_PER_INCH - 1.0) < 1e-3 else "mm"
        opts = replace(opts, var_file=profile.parameter_file, var_units=units)
    return opts


def _reader_options(subroutine_path, var_file, tool_table, start):
    """--subroutine-path, --var-file, --tool-table, --start -> gcode.reader.ReadOptions
    (None: the defaults)."""
    from .gcode.reader import ReadOptions

    if not subroutine_path and var_file is None and tool_table is None and not start:
        return None
    return ReadOptions(subroutine_path=tuple(subroutine_path), var_file=var_file, tool_table=tool_table,
                       start=tuple(start) if start else None)


def _run_single(in_path, output, settings, report_path, plot_path, debug) -> int:
    try:
        report = run_one(in_path, output, settings, report_path, plot_path, freeze=True)
    except UsageProblem as e:
        click.echo(f"jerkpost: {e}", err=True)
        return 2
    except InputError as e:
        click.echo(str(e), err=True)
        return 2
    except JerkpostError as e:  # a LimitError or PathError that escaped: still bad input
        click.echo(f"{in_path}: {e}", err=True)
        return 2
    except SelfCheckFailure as e:
        if debug:
            traceback.print_exc()
        click.echo(f"jerkpost: internal error: {e} (this is a bug)", err=True)
        return 1
    except (OutputError, WorkerDied) as e:
        click.echo(f"jerkpost: {e}", err=True)
        return 1
    except (KeyboardInterrupt, interrupts.Interrupted) as e:
        return _interrupted(e)
    except Exception as e:  # noqa: BLE001
        if debug:
            traceback.print_exc()
        click.echo(f"jerkpost: internal error: {type(e).__name__}: {e} (this is a bug; --debug shows the traceback)", err=True)
        return 1
    if not settings.quiet:
        from .output.report import summary

        click.echo(summary(report), err=True)
    return 0


def _interrupted(e: BaseException) -> int:
    name = e.name if isinstance(e, interrupts.Interrupted) else "SIGINT"
    click.echo(f"jerkpost: interrupted by {name}: stopped, temporary files removed", err=True)
    return interrupts.exit_status(e)


def _run_batch(inputs, out_dir, settings, jobs, debug) -> int:
    """Batch mode (``batch.py``): every file on its own, one line each; the exit status
    is 0 only if every file succeeded, else 1 if any had an internal error, else 2."""
    from .batch import BatchTask, run_batch

    try:
        make_folder(out_dir)
    except OutputError as e:
        click.echo(f"jerkpost: {e}", err=True)
        return 1
    tasks, seen = [], {}
    one = RunSettings(**{**settings.__dict__, "progress": False, "jobs": 1})
    for p in inputs:
        out_path, rep = _batch_output(p, out_dir, settings.fmt)
        for target in (out_path, rep):  # a.ngc and a.tap write DIR/a.json both
            if target in seen:
                raise click.UsageError(f"{p} and {seen[target]} would both write {target}")
            seen[target] = p
        tasks.append(BatchTask(p, out_path, rep, one, debug))
    try:
        failed = run_batch(tasks, jobs, lambda r: click.echo(r.line))
    except (KeyboardInterrupt, interrupts.Interrupted) as e:
        return _interrupted(e)
    names = f"; failed: {', '.join(r.in_path for r in failed)}" if failed else ""
    if failed or not settings.quiet:  # -q: nothing more when every file succeeded
        click.echo(f"{len(inputs) - len(failed)} of {len(inputs)} programs re-timed{names}", err=True)
    if not failed:
        return 0
    return 1 if any(r.status == 1 for r in failed) else 2


@main.command("verify")
@click.argument("stream", type=click.Path(dir_okay=False))
@click.option("--machine", metavar="PROFILE", help="machine profile: TOML file, a bundled name, or a LinuxCNC machine INI file")
@_limit_opts
@click.option("--program", "program_file", type=click.Path(dir_okay=False), default=None,
              help="the G-code program: source lines and deviation from its path")
@click.option("--allowance", type=float, default=DEFAULT_ALLOWANCE, show_default=True,
              help="relative allowance: a ratio up to 1 + allowance passes")
@click.option("--ends", type=click.Choice(["rest", "trim"]), default="rest", show_default=True,
              help="rest: the machine is at rest before and after the stream; trim: check only full windows")
@click.option("--max-deviation", type=float, default=None, callback=_positive, metavar="MM",
              help="with --program: fail (exit 3) if the stream strays further than this from the path")
@click.option("--json", "json_out", default=None, metavar="FILE", help="write the report as JSON to FILE ('-' for stdout)")
@_reader_opts
def verify_command(stream, machine, program_file, allowance, ends, max_deviation, json_out, subroutine_path, var_file,
                   tool_table, start, **limit_values):
    """Check a timed motion (CSV or .npy stream) against per-axis limits.

    Exit status 0 when every limit holds within the allowance (and, with --max-deviation,
    the stream stays that close to the program's path), 3 when not, 2 for bad input.
    """
    from .verify.check import format_report, verify_files

    try:
        m = resolve_machine(machine, _overrides(limit_values), require=True)
        reader = machine_reader_options(m.profile, _reader_options(subroutine_path, var_file, tool_table, start))
        rep = verify_files(stream, m.limits, allowance, program_file, ends, reader, max_deviation)
    except (InputError, ValueError, OSError) as e:
        click.echo(f"jerkpost verify: {e}", err=True)
        sys.exit(2)
    if json_out == "-":
        click.echo(json.dumps(rep.to_dict(), indent=2))
    else:
        click.echo(format_report(rep))
        if json_out:
            try:
                with open(json_out, "w", encoding="utf-8") as f:
                    json.dump(rep.to_dict(), f, indent=2)
                    f.write("\n")
            except OSError as e:
                click.echo(f"jerkpost verify: {json_out}: cannot write: {e.strerror}", err=True)
                sys.exit(2)
    sys.exit(0 if rep.ok else 3)


# --- filter: LinuxCNC's [FILTER] program ------------------------------------------------
class _OneLineUsage(click.UsageError):
    """A usage error shown as one line (LinuxCNC shows the filter's stderr to the user)."""

    def show(self, file=None):
        click.echo(f"jerkpost filter: {self.format_message()}", err=True)


class _FilterCommand(click.Command):
    def parse_args(self, ctx, args):
        try:
            return super().parse_args(ctx, args)
        except click.UsageError as e:
            raise _OneLineUsage(e.format_message()) from None


@main.command("filter", cls=_FilterCommand)
@click.argument("program", metavar="FILE")
@click.option("--machine", metavar="INI", required=True,
              help="the machine's LinuxCNC INI file (or a TOML profile)")
@_limit_opts
@click.option("--tolerance", type=float, callback=_positive, help="path tolerance of the fitted curves (mm)")
@click.option("--period", type=float, default=None, callback=_period,
              help="period of the limit check (s)  [default: the INI's [EMCMOT] SERVO_PERIOD, else 0.001]")
@click.option("--mode", type=click.Choice(("blocks", "inverse-time")), default="blocks", show_default=True,
              help="G-code output mode")
@click.option("--planner", type=click.Choice(("auto", "exact", "robust")), default="auto", show_default=True,
              help="auto: the robust engine; exact: the paper's greedy engine (jerk limits only)")
@click.option("--chord-error", type=float, callback=_positive, help="bound on the chord error at the period (mm)")
@click.option("--jobs", type=click.IntRange(min=1), default=None,
              help="processes that fit and plan at once  [default: 2, or 1 on a single CPU]")
def filter_command(program, machine, tolerance, period, mode, planner, chord_error, jobs, **limit_values):
    """Re-time FILE for LinuxCNC: G-code on stdout, FILTER_PROGRESS=N on stderr.

    For the machine's INI file:

    \b
        [FILTER]
        PROGRAM_EXTENSION = .ngc Jerk-limited G-code
        ngc = jerkpost filter --machine /path/machine.ini

    On failure nothing is written to stdout, one line to stderr, and the exit status
    is 2 (bad input) or 1 (internal error).
    """
    from .linuxcnc_filter import run_filter

    settings = RunSettings(
        overrides=_overrides(limit_values), machine=machine, tolerance=tolerance, period=period, planner=planner,
        chord_error=chord_error, fmt="gcode", mode=mode, columns=(), quiet=True, progress=False, jobs=_jobs(jobs),
    )
    sys.exit(run_filter(program, settings))


def _jobs(jobs: int | None) -> int:
    """--jobs, or its default (:func:`jerkpost.postproc.api.auto_jobs`)."""
    from .api import auto_jobs

    return auto_jobs() if jobs is None else jobs
# --- end filter ------------------------------------------------------------------------


# --- the console script -------------------------------------------------------------
def console() -> None:
    """The ``jerkpost`` command: :func:`main`, then out of the process at once.  By then
    every output is written, checked and closed (or removed); Python's own exit would
    go on to free the run's objects one by one: 0.36-0.38 s after the 100,000-block
    program, 0.055-0.072 s after a one-line one (measured 2026-12-21, docs/results/
    planner.md).  Only the standard streams are left to flush.  numba's first compiled
    call skips its BLAS check (:mod:`.numba_blas`: 0.3-0.4 s in each process that plans
    a curve)."""
    from . import numba_blas

    numba_blas.install()
    try:
        main()
        status = 0
    except SystemExit as e:
        status = e.code
    if status is None:
        status = 0
    elif not isinstance(status, int):  # SystemExit("message"): printed, status 1, as Python does
        print(status, file=sys.stderr)
        status = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can reach it
            pass
    os._exit(status)


if __name__ == "__main__":  # python -m jerkpost.postproc.cli
    console()
