"""Read every corpus program with jerkpost's reader and with rs274 (run by hand).

    python3 benchmarks/corpus_reader.py [--corpus DIR] [--no-compare] [FILES...]

For each program prints one line: whether jerkpost reads it (or its FILE:LINE refusal),
whether a stream can be written (``check_streamable``), the reader's warnings, and,
with rs274 installed, whether rs274 accepts it and whether the motion agrees with
rs274's canonical moves (tests/helpers/rs274.py ``compare``: end points, arc centres,
feeds and dwells to rs274's printed decimals, in order).  ``--no-compare`` only reads
(for running against an older tree that has no harness of this form).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CORPUS = REPO.parent / "shared" / "corpus"
#: the tool table standalone rs274 2.9 reads when given none (its lengths in inches):
#: jerkpost reads it too when comparing, so that G43 H1 means the same tool
RS274_TOOLS = Path("/usr/share/doc/linuxcnc/examples/sample-configs/common/tool.tbl")


def one(path: Path, do_compare: bool) -> str:
    from jerkpost.postproc.errors import InputError
    from jerkpost.postproc.gcode.reader import read_file
    from jerkpost.postproc.output.stream_writer import check_streamable

    t0 = time.perf_counter()
    try:
        if do_compare and RS274_TOOLS.exists():
            from jerkpost.postproc.gcode.reader import ReadOptions

            program = read_file(path, ReadOptions(tool_table=str(RS274_TOOLS), var_units="inch"))
        else:
            program = read_file(path)
    except InputError as exc:
        read = f"refused: {str(exc).split(': ', 1)[-1]}"
        program = None
    else:
        read = f"read in {time.perf_counter() - t0:.2f} s ({len(program.motions)} motions)"
    parts = [f"{path.name}: {read}"]
    if program is not None:
        try:
            check_streamable(program)
            parts.append("streamable")
        except InputError as exc:
            parts.append(f"no stream: {str(exc).split(': ', 1)[-1][:120]}")
        for w in getattr(program, "warnings", ()):
            parts.append(f"warning: {w.split(': ', 1)[-1][:100]}")
    if do_compare:
        sys.path.insert(0, str(REPO))
        from tests.helpers.rs274 import RS274, compare, run_rs274

        if RS274:
            ref = run_rs274(path, timeout=600)
            if not ref.ok:
                parts.append(f"rs274 rejects: {ref.error}")
            elif program is not None:
                problems = compare(program, ref)
                parts.append("motion agrees with rs274" if not problems else f"DIFFERS: {problems[0]}")
            else:
                parts.append("rs274 accepts")
    return "; ".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--corpus", default=str(CORPUS))
    ap.add_argument("--no-compare", action="store_true")
    a = ap.parse_args(argv)
    files = [Path(f) for f in a.files] or sorted(
        p for p in Path(a.corpus).iterdir() if p.suffix.lower() in (".ngc", ".nc", ".gcode"))
    for f in files:
        print(one(f, not a.no_compare), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
