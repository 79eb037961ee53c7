"""O-word control flow as LinuxCNC runs it: subroutines, conditionals and loops.

Each file is indexed once (:class:`CodeFile`): every O-word line, matched by label with a
stack, so that ``if``/``elseif``/``else``/``endif``, ``while``/``endwhile``,
``do``/``while``, ``repeat``/``endrepeat`` and ``sub``/``endsub`` know their partners
and ``break``/``continue``/``return`` their enclosing block.  A structure left open at
the end of its file is an error naming the line that opened it.

Calls (``o<name> call [a] [b] ...``) set #1 .. #30 from the arguments in a new frame
(the caller's #1 .. #30 come back on return) with its own local named parameters;
``return [v]`` / ``endsub [v]`` set ``#<_value>`` and ``#<_value_returned>``.  A
subroutine is looked up in the calling file, then in the main file, then as
``<name>.ngc`` in the main program's folder and each ``subroutine_path`` folder (in that
order; LinuxCNC's SUBROUTINE_PATH), whose ``o<name> sub`` ... ``endsub`` it runs.

Budgets, stated so that a runaway program is an error naming its line, never a hang:
``LOOP_BUDGET`` passes through one loop (each entry counts afresh) and ``CALL_DEPTH``
nested calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from .lexer import LexError, oword_label, split_comments, squeeze

#: passes through one loop before it is an error (10x the 100,000-line benchmark's need)
LOOP_BUDGET = 1_000_000
#: nested subroutine calls before it is an error (LinuxCNC's interpreter stack is 50 deep)
CALL_DEPTH = 50


class FlowError(Exception):
    """(file, 1-based line, message)."""

    def __init__(self, file: str, line: int, message: str):
        super().__init__(message)
        self.file, self.line, self.message = file, line, message


@dataclass
class CodeFile:
    """One file's lines and its O-word structure (indices are 0-based line numbers)."""

    name: str
    lines: list
    owords: dict = field(default_factory=dict)  # index -> (label, keyword)
    subs: dict = field(default_factory=dict)  # label -> (sub index, endsub index)
    partner: dict = field(default_factory=dict)  # if/elseif/else -> next branch; loop ends
    endif: dict = field(default_factory=dict)  # if/elseif/else index -> endif index
    loop_of: dict = field(default_factory=dict)  # break/continue/loop end -> loop start
    loop_end: dict = field(default_factory=dict)  # loop start -> its last line
    sub_end: dict = field(default_factory=dict)  # sub index -> endsub index

    def fail(self, index: int, message: str):
        raise FlowError(self.name, index + 1, message)


_OPENERS = ("sub", "if", "while", "do", "repeat")


def index_file(name: str, lines: list) -> CodeFile:
    """Scan ``lines`` for O-words and match them (see the module docstring)."""
    cf = CodeFile(name, lines)
    stack: list = []  # (keyword, label, index, [branch indices])
    for k, raw in enumerate(lines):
        if "o" not in raw and "O" not in raw:
            continue
        try:
            parts, _ = split_comments(raw.strip().lstrip("/"))
        except LexError:
            continue  # reported when the line runs
        code = squeeze(parts)
        if code.startswith("n"):
            code = code.lstrip("n0123456789.")
        hit = oword_label(code)
        if hit is None:
            continue
        cf.owords[k] = hit
        _match(cf, stack, k, *hit)
    if stack:
        kw, label, k, _ = stack[-1]
        cf.fail(k, f"o{label} {kw} is never closed (no o{label} {_CLOSER[kw]})")
    return cf


_CLOSER = {"sub": "endsub", "if": "endif", "while": "endwhile", "do": "while", "repeat": "endrepeat"}


def _top(cf, stack, k, label, kw, wanted):
    if not stack or stack[-1][1] != label or stack[-1][0] not in wanted:
        where = f" (o{stack[-1][1]} {stack[-1][0]} on line {stack[-1][2] + 1} is open)" if stack else ""
        cf.fail(k, f"o{label} {kw} without a matching o{label} {'/'.join(wanted)}{where}")
    return stack[-1]


def _match(cf: CodeFile, stack: list, k: int, label: str, kw: str):
    if kw == "while" and stack and stack[-1][0] == "do" and stack[-1][1] == label:
        start = stack.pop()[2]
        cf.loop_end[start] = k
        cf.loop_of[k] = start
        return
    if kw in _OPENERS:
        if kw == "sub" and any(s[0] == "sub" for s in stack):
            cf.fail(k, f"o{label} sub inside another subroutine definition")
        stack.append((kw, label, k, [k]))
        return
    if kw in ("elseif", "else"):
        entry = _top(cf, stack, k, label, kw, ("if",))
        if cf.lines and kw == "elseif" and any(cf.owords[b][1] == "else" for b in entry[3]):
            cf.fail(k, f"o{label} elseif after o{label} else")
        entry[3].append(k)
        return
    if kw in ("endif", "endwhile", "endrepeat", "endsub"):
        opener = {"endif": "if", "endwhile": "while", "endrepeat": "repeat", "endsub": "sub"}[kw]
        kw0, _, start, branches = _top(cf, stack, k, label, kw, (opener,))
        stack.pop()
        if kw == "endif":
            for a, b in zip(branches, branches[1:] + [k]):
                cf.partner[a] = b
                cf.endif[a] = k
        elif kw == "endsub":
            if label in cf.subs:
                cf.fail(start, f"o{label} sub is defined twice (first on line {cf.subs[label][0] + 1})")
            cf.subs[label] = (start, k)
            cf.sub_end[start] = k
        else:
            cf.loop_end[start] = k
            cf.loop_of[k] = start
        return
    if kw in ("break", "continue"):
        for entry in reversed(stack):
            if entry[1] == label and entry[0] in ("while", "do", "repeat"):
                cf.loop_of[k] = entry[2]
                return
        cf.fail(k, f"o{label} {kw} outside an o{label} loop")
    if kw == "return":
        if not any(e[0] == "sub" and e[1] == label for e in stack):
            cf.fail(k, f"o{label} return outside the o{label} subroutine")


def find_sub_file(label: str, main_path: Path | None, search: tuple) -> Path | None:
    """``<name>.ngc`` for ``o<name> call`` in the main program's folder or ``search``."""
    if not label.startswith("<"):
        return None
    stem = label[1:-1]
    dirs = ([main_path.parent] if main_path is not None else []) + [Path(d) for d in search]
    for d in dirs:
        for cand in (d / f"{stem}.ngc", d / f"{stem}.NGC"):
            if cand.is_file():
                return cand
        try:  # LinuxCNC folds names to lower case; the file may not be
            for f in d.iterdir():
                if f.suffix.lower() == ".ngc" and f.stem.lower() == stem:
                    return f
        except OSError:
            continue
    return None


@dataclass
class _Call:
    """One running file level: the code, the next line, and (in a call) the label."""

    code: CodeFile
    pc: int
    label: str | None = None
    passes: dict = field(default_factory=dict)  # loop start -> passes so far
    repeats: dict = field(default_factory=dict)  # repeat start -> passes left


class Executor:
    """Runs the lines of the main file through O-word control flow.

    ``line(code, index, visit)`` is called for every non-O-word line that runs;
    ``evaluate(code, index)`` returns the O-word line's compiled :class:`~.lexer.OWord`
    with its arguments evaluated (a list of floats); ``params`` is the
    :class:`~.parameters.Parameters` store; ``host.ended`` says the program has ended.
    ``host.run_lines(code, index, end, owords)``, where the host has it, may run the
    plain lines from ``index`` on, outside a loop or call (each runs once: visit 0),
    up to ``end`` and before the next O-word, itself, and returns the index of the
    first line it did not run (``index`` for none): the same as ``line`` for each.
    """

    def __init__(self, main: CodeFile, main_path, search, params, line, evaluate, host):
        self.stack = [_Call(main, 0)]
        self.main, self.main_path, self.search = main, main_path, tuple(search)
        self.params, self.line, self.evaluate, self.host = params, line, evaluate, host
        self.files: dict = {}
        self.visits: dict = {}
        self.doing_break = self.doing_continue = False

    def run(self):
        stack, host, line = self.stack, self.host, self.line
        run_lines = getattr(host, "run_lines", None)
        while stack:
            call = stack[-1]
            code, k = call.code, call.pc
            owords, n = code.owords, len(code.lines)
            repeating = len(stack) > 1 or bool(call.passes)
            while k < n and k not in owords:  # the plain lines up to the next O-word
                if run_lines is not None and not repeating:
                    k = call.pc = run_lines(code, k, n, owords)
                    if k >= n or k in owords:
                        break
                call.pc = k + 1
                visit = 0
                if repeating:
                    key = (id(code), k)
                    visit = self.visits.get(key, -1) + 1
                    self.visits[key] = visit
                line(code, k, visit)
                if host.ended and len(stack) > 1:
                    return
                k += 1
            if k >= n:
                if len(stack) > 1:  # pragma: no cover - endsub is always found by the index
                    code.fail(k - 1, "subroutine file ended inside the subroutine")
                return
            self._oword(call, code, k, owords[k][1])

    # ------------------------------------------------------------ O-words
    def _oword(self, call, code, k, kw):
        if self.host.ended:
            call.pc = k + 1
            self.line(code, k, 0)  # after the end: kept as a comment
            return
        if kw == "sub":
            call.pc = code.sub_end[k] + 1
        elif kw in ("endsub", "return"):
            self._return(call, code, k, kw)
        elif kw == "call":
            self._call(call, code, k)
        elif kw == "if":
            self._branch(call, code, k)
        elif kw in ("elseif", "else"):
            call.pc = code.endif[k] + 1  # end of the branch that ran
        elif kw == "endif":
            call.pc = k + 1
        else:
            self._loop(call, code, k, kw)

    def _cond(self, code, k) -> bool:
        ow, args = self.evaluate(code, k)
        if len(args) != 1:
            code.fail(k, f"o{ow.label} {ow.keyword} needs one [condition]")
        return args[0] != 0.0

    def _branch(self, call, code, k):
        b = k
        while True:
            kw = code.owords[b][1]
            if kw == "endif" or kw == "else":
                call.pc = b + 1
                return
            if self._cond(code, b):
                call.pc = b + 1
                return
            b = code.partner[b]

    def _count(self, call, code, start):
        n = call.passes.get(start, 0) + 1
        if n > LOOP_BUDGET:
            label = code.owords[start][0]
            code.fail(start, f"o{label} loop did not end within {LOOP_BUDGET:,} passes "
                             "(jerkpost's loop budget): a runaway loop?")
        call.passes[start] = n

    def _exit_loop(self, call, code, start):
        call.passes.pop(start, None)
        call.repeats.pop(start, None)
        call.pc = code.loop_end[start] + 1

    def _forward(self, call, code, start):
        self._count(call, code, start)
        call.pc = start + 1

    def _loop(self, call, code, k, kw):
        if kw == "while" and k in code.loop_of:  # closing while of a do loop
            self._do_end(call, code, code.loop_of[k])
        elif kw == "while":
            if self._cond(code, k):
                self._forward(call, code, k)
            else:
                self._end_skipped(call, code, k)
        elif kw in ("endwhile", "endrepeat"):
            call.pc = code.loop_of[k]  # back to the loop's first line
        elif kw == "do":
            self._forward(call, code, k)
        elif kw == "repeat":
            self._repeat(call, code, k)
        else:
            self._break_continue(call, code, k, kw)

    def _break_continue(self, call, code, k, kw):
        """LinuxCNC skips to the loop's last line and marks the jump in two flags of the
        interpreter (doing_break, doing_continue) that only some paths clear: a break
        out of a while loop makes the NEXT do-while loop stop after one pass, and a
        continue in a do loop makes the next skipped while/repeat end loop back once
        more (interp_o_word.cc).  rs274 does so, and so does jerkpost."""
        start = code.loop_of[k]
        skw = code.owords[start][1]
        if skw not in ("while", "do"):
            code.fail(k, f"o{code.owords[k][0]} {kw}: no matching while/do loop (LinuxCNC "
                         "allows break and continue only in while and do loops)")
        if kw == "break":
            self.doing_break = True
        else:
            self.doing_continue = True
        if skw == "do":
            self._do_end(call, code, start)
        else:
            self._end_skipped(call, code, start)

    def _do_end(self, call, code, start):
        if self._cond(code, code.loop_end[start]) and not self.doing_break:
            self._forward(call, code, start)
        else:
            self.doing_break = False
            self._exit_loop(call, code, start)

    def _end_skipped(self, call, code, start):
        """The loop's endwhile/endrepeat reached by skipping."""
        if self.doing_continue:
            self.doing_continue = False
            call.pc = start
        else:
            self._exit_loop(call, code, start)

    def _repeat(self, call, code, k):
        left = call.repeats.get(k)
        if left is None:
            ow, args = self.evaluate(code, k)
            if len(args) != 1:
                code.fail(k, f"o{ow.label} repeat needs one [count]")
            left = int(math.floor(args[0] + 0.5))
        if left > 0:
            call.repeats[k] = left - 1
            self._forward(call, code, k)
        else:
            call.repeats.pop(k, None)
            self._end_skipped(call, code, k)

    # ------------------------------------------------------------ calls
    def _call(self, call, code, k):
        ow, args = self.evaluate(code, k)
        if len(self.stack) > CALL_DEPTH:
            code.fail(k, f"o{ow.label} call: more than {CALL_DEPTH} nested calls (runaway recursion?)")
        target, start = self._find(code, k, ow.label)
        call.pc = k + 1
        self.params.push(list(args))
        self.params.globals["_value_returned"] = 0.0
        self.stack.append(_Call(target, start + 1, ow.label))

    def _find(self, code, k, label):
        for cf in (code, self.main, *self.files.values()):
            if cf is not None and label in cf.subs:
                return cf, cf.subs[label][0]
        path = find_sub_file(label, self.main_path, self.search)
        if path is None:
            dirs = ([str(self.main_path.parent)] if self.main_path is not None else []) + list(self.search)
            where = (f"no {label[1:-1]}.ngc in {', '.join(dirs) or 'any folder'}"
                     if label.startswith("<") else "numbered subroutines are not searched in files")
            code.fail(k, f"o{label} call: subroutine not defined in the program and {where} "
                         "(--subroutine-path DIR adds a folder)")
        try:
            text = path.read_bytes().decode("utf-8", errors="replace")
        except OSError as exc:
            code.fail(k, f"o{label} call: cannot read {path}: {exc.strerror or exc}")
        lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
        cf = index_file(str(path), lines)
        self.files[str(path)] = cf
        if label not in cf.subs:
            code.fail(k, f"o{label} call: {path} has no o{label} sub ... o{label} endsub")
        return cf, cf.subs[label][0]

    def _return(self, call, code, k, kw):
        ow, args = self.evaluate(code, k)
        if call.label != ow.label:
            code.fail(k, f"o{ow.label} {kw} outside a call of o{ow.label}")
        if args:
            self.params.globals["_value"] = args[0]
            self.params.globals["_value_returned"] = 1.0
        self.params.pop()
        self.stack.pop()
