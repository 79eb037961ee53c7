"""One line of RS274/NGC code -> comments and a :class:`Statement` (LinuxCNC's lexical rules).

Whitespace outside comments is removed and letters are folded to lower case (named
parameters and subroutine names too, as LinuxCNC does).  ``(...)`` comments (not nested,
closed on the line) and ``;`` comments (to the end of the line) may be mixed.

A statement is either an O-word (``o<name> call [1] [2]``, ``o100 if [#1 GT 0]`` ...:
:class:`OWord`) or a list of items: words (letter and value) and parameter settings
(``#1 = 2``, ``#<depth> = [#1 * 2]``, ``#[#2] = 0``: target and value).  Values are
compiled by :mod:`.expressions` (constants are plain floats).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .expressions import ExprSyntaxError, Parser, Value

#: O-word keywords (interp_read.cc read_o)
OWORD_KEYWORDS = ("sub", "endsub", "call", "return", "if", "elseif", "else", "endif",
                  "while", "endwhile", "do", "repeat", "endrepeat", "break", "continue")
_OWORD_RE = re.compile(r"o(<[^>]*>|\d+)(" + "|".join(sorted(OWORD_KEYWORDS, key=len, reverse=True)) + ")")
_PLAIN_NUM = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)")
_LETTERS = frozenset("abcdefghijklmnpqrstuvwxyz@^$")


class LexError(Exception):
    """A message for the current line."""


@dataclass(frozen=True)
class OWord:
    """``o<label> keyword args``: label as written ("<name>" or "100"), args compiled."""

    label: str
    keyword: str
    args: tuple


@dataclass(frozen=True)
class Statement:
    """Words (letter, value) and settings (target, value) in line order; ``plain`` is True
    when every value is a constant and nothing is set (the line needs no evaluation)."""

    words: tuple
    settings: tuple
    plain: bool


def code_spans(text: str) -> list[tuple[int, int]]:
    """(start, end) ranges of ``text`` outside comments (LinuxCNC rules): ``(...)``
    comments, not nested, closed on the line, and ``;`` to the end of the line, mixed in any
    order.  The one definition of a comment, for the reader and for the writer that edits
    lines in place."""
    if "(" not in text and ";" not in text:  # most lines: no comment, one span
        return [(0, len(text))]
    spans = []
    i, n = 0, len(text)
    while i < n:
        p = text.find("(", i)
        q = text.find(";", i)
        if q != -1 and (p == -1 or q < p):
            spans.append((i, q))
            return spans
        if p == -1:
            spans.append((i, n))
            return spans
        spans.append((i, p))
        e = text.find(")", p + 1)
        if e == -1:
            raise LexError("unclosed comment '(' on this line")
        if "(" in text[p + 1:e]:
            raise LexError("nested comment '(' inside '(...)'")
        i = e + 1
    return spans


def split_comments(text: str):
    """Split a line into code parts and comment texts (:func:`code_spans`)."""
    spans = code_spans(text)
    code = [text[a:b] for a, b in spans]
    comments = []
    for (_, b), nxt in zip(spans, [s[0] for s in spans[1:]] + [len(text)]):
        if b < len(text):
            comments.append(text[b + 1:nxt - 1] if text[b] == "(" else text[b + 1:])
    return code, comments


def comments_of(text: str) -> str:
    """The comments of a line as written (``(...)`` and a final ``; ...``), in order,
    joined by a space: what a line rewritten from its words keeps (a (MSG, ...) is an
    operator message)."""
    spans = code_spans(text)
    ends = [b for _, b in spans]
    starts = [a for a, _ in spans[1:]] + [len(text)]
    return " ".join(text[b:a].strip() for b, a in zip(ends, starts) if b < a and text[b:a].strip())


def squeeze(parts) -> str:
    """Code parts -> one lower-case string without whitespace."""
    return "".join("".join(parts).split()).lower()


def oword_label(code: str) -> tuple[str, str] | None:
    """(label, keyword) of an O-word line (code squeezed), else None."""
    if not code.startswith("o"):
        return None
    m = _OWORD_RE.match(code)
    if m is None:
        return None
    return m.group(1), m.group(2)


def parse_oword(code: str) -> OWord:
    m = _OWORD_RE.match(code)
    if m is None:
        raise LexError("cannot read the O-word (o<name> or oNUMBER followed by sub, call, if, "
                       "while, ...)")
    label, keyword = m.group(1), m.group(2)
    p = Parser(code)
    p.pos = m.end()
    args = []
    try:
        while p.peek():
            if p.peek() != "[":
                p.fail("O-word arguments must be [expressions]")
            args.append(p.bracketed())
    except ExprSyntaxError as exc:
        raise LexError(str(exc)) from None
    return OWord(label, keyword, tuple(args))


def parse_statement(code: str) -> Statement:
    """Items of a squeezed, comment-free line that is not an O-word."""
    p = Parser(code)
    words, settings = [], []
    plain = True
    try:
        while p.pos < len(code):
            c = code[p.pos]
            if c == "#":
                target = _setting_target(p)
                if p.peek() != "=":
                    p.fail("'=' missing in a parameter setting")
                p.pos += 1
                settings.append((target, p.value()))
                plain = False
            elif c in _LETTERS:
                p.pos += 1
                v: Value = p.value()
                if v.__class__ is not float:
                    plain = False
                words.append((c.upper(), v))
            else:
                p.fail("bad character (not a word letter)")
    except ExprSyntaxError as exc:
        raise LexError(str(exc)) from None
    return Statement(tuple(words), tuple(settings), plain)


def _setting_target(p: Parser):
    """The parameter a ``#... =`` sets: ("num", value) or ("named", name)."""
    p.pos += 1  # '#'
    if p.peek() == "<":
        return ("named", p.name())
    m = _PLAIN_NUM.match(p.text, p.pos)
    if m is not None and p.text[m.end():m.end() + 1] == "=":
        p.pos = m.end()
        return ("num", float(m.group(0)))
    return ("num", p.value())
