"""RS274/NGC expressions as LinuxCNC 2.9 evaluates them, compiled once into closures.

A value is a number, a parameter (``#5``, ``#[1+2]``, ``##1``, ``#<name>``), a unary
function of a bracketed expression (``SIN[30]``, ``ATAN[y]/[x]``, ``EXISTS[#<n>]``), a
sign applied to a value (``-#1``: the sign binds to the VALUE, so ``[-2**2]`` is 4), or a
bracketed expression.  Inside brackets, binary operators with LinuxCNC's precedence
(interp_internal.cc ``precedence``), evaluated left to right at equal precedence
(interp_read.cc ``read_real_expression``, a stack machine), so ``2**3**2`` is 64:

    6  **
    5  *  /  MOD
    4  +  -
    3  EQ NE GT GE LT LE
    2  AND OR XOR

Semantics (interp_execute.cc ``execute_binary1/2``, ``execute_unary``):
``/`` by zero is an error; ``MOD`` is C's fmod made non-negative by adding |b|;
``a ** b`` with a < 0 and b not an integer is an error; EQ/NE compare with the
tolerance 1e-6 (TOLERANCE_EQUAL), LT/LE/GT/GE exactly (rs274 2.9, measured: the
LinuxCNC source of today also lets LE/GE within the tolerance); AND/OR/XOR give 1.0 or 0.0 with any
non-zero value true.  Trigonometry is in degrees, computed in C long double as LinuxCNC
does (``x * M_PIl / 180``); numpy's ``longdouble`` is the same 80-bit type on x86-64, so
edge values such as ``FIX[SIN[30] * 2]`` come out as rs274 prints them.  ROUND rounds
half away from zero; FIX is floor, FUP ceil.  Every value that comes out NaN or infinite
is an error, as in ``read_real_value``.
"""

from __future__ import annotations

import math
import re
from typing import Callable

import numpy as np

#: LinuxCNC TOLERANCE_EQUAL (interp_internal.hh)
TOLERANCE_EQUAL = 1e-6

_LD = np.longdouble
_PI_L = _LD("3.14159265358979323846264338327950288")
_180_L = _LD(180)


class ExprError(Exception):
    """A message for the current line (bad syntax or a value that cannot be computed)."""


class ExprSyntaxError(ExprError):
    """The text is not an expression."""


def _deg_in(x: float):
    return _LD(x) * _PI_L / _180_L


def _finite(v: float) -> float:
    if v != v:
        raise ExprError("calculation resulted in 'not a number'")
    if v in (math.inf, -math.inf):
        raise ExprError("calculation resulted in 'infinity'")
    return v


def _acos(x):
    if x < -1.0 or x > 1.0:
        raise ExprError(f"argument to ACOS out of range ({x:g})")
    return float(np.arccos(_LD(x)) * _180_L / _PI_L)


def _asin(x):
    if x < -1.0 or x > 1.0:
        raise ExprError(f"argument to ASIN out of range ({x:g})")
    return float(np.arcsin(_LD(x)) * _180_L / _PI_L)


def _ln(x):
    if x <= 0.0:
        raise ExprError(f"zero or negative argument to LN ({x:g})")
    return math.log(x)


def _sqrt(x):
    if x < 0.0:
        raise ExprError(f"negative argument to SQRT ({x:g})")
    return math.sqrt(x)


def _round(x):
    return float(int(x + (-0.5 if x < 0.0 else 0.5)))


def _exp(x):
    try:
        return math.exp(x)
    except OverflowError:
        raise ExprError("calculation resulted in 'infinity'") from None


UNARY: dict[str, Callable[[float], float]] = {
    "abs": abs,
    "acos": _acos,
    "asin": _asin,
    "cos": lambda x: float(np.cos(_deg_in(x))),
    "exp": _exp,
    "fix": lambda x: float(math.floor(x)),
    "fup": lambda x: float(math.ceil(x)),
    "ln": _ln,
    "round": _round,
    "sin": lambda x: float(np.sin(_deg_in(x))),
    "sqrt": _sqrt,
    "tan": lambda x: float(np.tan(_deg_in(x))),
}


def atan_deg(y: float, x: float) -> float:
    """ATAN[y]/[x]: atan2 in degrees (long double, as LinuxCNC)."""
    return float(np.arctan2(_LD(y), _LD(x)) * _180_L / _PI_L)


def _div(a, b):
    if b == 0.0:
        raise ExprError("attempt to divide by zero")
    return a / b


def _mod(a, b):
    if b == 0.0:
        raise ExprError("attempt to compute MOD with a zero divisor")
    r = math.fmod(a, b)
    return r + abs(b) if r < 0.0 else r


def _pow(a, b):
    if a < 0.0 and math.floor(b) != b:
        raise ExprError("attempt to raise a negative number to a non-integer power")
    if a == 0.0 and b < 0.0:
        raise ExprError("calculation resulted in 'infinity'")
    try:
        return math.pow(a, b)
    except OverflowError:
        raise ExprError("calculation resulted in 'infinity'") from None


BINARY: dict[str, tuple[int, Callable[[float, float], float]]] = {
    "**": (6, _pow),
    "*": (5, lambda a, b: a * b),
    "/": (5, _div),
    "mod": (5, _mod),
    "+": (4, lambda a, b: a + b),
    "-": (4, lambda a, b: a - b),
    "eq": (3, lambda a, b: 1.0 if abs(a - b) < TOLERANCE_EQUAL else 0.0),
    "ne": (3, lambda a, b: 1.0 if abs(a - b) >= TOLERANCE_EQUAL else 0.0),
    "le": (3, lambda a, b: 1.0 if a <= b else 0.0),
    "ge": (3, lambda a, b: 1.0 if a >= b else 0.0),
    "lt": (3, lambda a, b: 1.0 if a < b else 0.0),
    "gt": (3, lambda a, b: 1.0 if a > b else 0.0),
    "and": (2, lambda a, b: 0.0 if a == 0.0 or b == 0.0 else 1.0),
    "or": (2, lambda a, b: 1.0 if a != 0.0 or b != 0.0 else 0.0),
    "xor": (2, lambda a, b: 1.0 if (a == 0.0) != (b == 0.0) else 0.0),
}

_OP_RE = re.compile(r"\*\*|[*/+\-\]]|mod|eq|ne|gt|ge|lt|le|and|xor|or")
_NUM_RE = re.compile(r"[+-]*[0-9.]*")
_FUNC_RE = re.compile(r"[a-z]+")
_NAME_RE = re.compile(r"<([^>]*)>")

#: a compiled value: a float, or a function of the evaluation context
Value = float | Callable


class Context:
    """What an expression reads: ``num(i)`` numbered parameters, ``named(name)`` and
    ``exists(name)`` named ones (name lower-case, spaces removed)."""

    def num(self, index: int) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def named(self, name: str) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def exists(self, name: str) -> bool:  # pragma: no cover - interface
        raise NotImplementedError


def evaluate(v: Value, ctx: Context) -> float:
    return v if v.__class__ is float else v(ctx)


def param_index(x: float) -> int:
    """A parameter number: an integer within 0.0001 (read_integer_value), 1 .. 5601."""
    i = round(x)
    if abs(x - i) > 1e-4:
        raise ExprError(f"parameter number {x:g} is not an integer")
    if i < 1 or i > 5601:
        raise ExprError(f"parameter number {i} out of range (1 .. 5601)")
    return int(i)


class Parser:
    """Reads values from one comment-free, space-free, lower-case line of code."""

    def __init__(self, text: str):
        self.text = text
        self.pos = 0

    def fail(self, what: str):
        rest = self.text[self.pos:self.pos + 20]
        raise ExprSyntaxError(f"{what} at {rest!r}" if rest else f"{what} at the end of the line")

    def peek(self) -> str:
        return self.text[self.pos:self.pos + 1]

    # ------------------------------------------------------------ values
    def value(self) -> Value:
        c = self.peek()
        if not c:
            self.fail("a value is missing")
        if c == "[":
            return self.bracketed()
        if c == "#":
            return self.parameter()
        nxt = self.text[self.pos + 1:self.pos + 2]
        if c in "+-" and nxt and not nxt.isdigit() and nxt != ".":
            self.pos += 1
            inner = self.value()
            if c == "+":
                return inner
            if inner.__class__ is float:
                return -inner
            return lambda ctx, f=inner: -f(ctx)
        if "a" <= c <= "z":
            return self.unary()
        return self.number()

    def number(self) -> float:
        m = _NUM_RE.match(self.text, self.pos)
        tok = m.group(0)
        body = tok.lstrip("+-")
        if len(tok) - len(body) > 1 or not any(ch.isdigit() for ch in body) or body.count(".") > 1:
            self.fail("bad number")
        self.pos = m.end()
        return float(tok)

    def parameter(self) -> Value:
        self.pos += 1  # '#'
        if self.peek() == "<":
            name = self.name()
            return lambda ctx: ctx.named(name)
        index = self.value()
        if index.__class__ is float:
            i = param_index(index)
            return lambda ctx: ctx.num(i)
        return lambda ctx: ctx.num(param_index(index(ctx)))

    def name(self) -> str:
        m = _NAME_RE.match(self.text, self.pos)
        if m is None or not m.group(1):
            self.fail("bad parameter name (#<name>)")
        self.pos = m.end()
        return m.group(1)

    def unary(self) -> Value:
        m = _FUNC_RE.match(self.text, self.pos)
        word = m.group(0)
        for fname in ("exists", "atan", *UNARY):
            if word.startswith(fname):
                break
        else:
            self.fail("unknown function or operation")
        self.pos += len(fname)
        if self.peek() != "[":
            self.fail(f"left bracket missing after {fname.upper()}")
        if fname == "exists":
            return self.exists()
        arg = self.bracketed()
        if fname == "atan":
            if self.text[self.pos:self.pos + 2] != "/[":
                self.fail("ATAN needs the form ATAN[y]/[x]")
            self.pos += 1
            x = self.bracketed()
            return _fold(lambda ctx: _finite(atan_deg(evaluate(arg, ctx), evaluate(x, ctx))), arg, x)
        fn = UNARY[fname]
        return _fold(lambda ctx: _finite(fn(evaluate(arg, ctx))), arg)

    def exists(self) -> Value:
        self.pos += 1  # '['
        if self.text[self.pos:self.pos + 2] != "#<":
            self.fail("EXISTS needs a named parameter: EXISTS[#<name>]")
        self.pos += 1
        name = self.name()
        if self.peek() != "]":
            self.fail("right bracket missing after EXISTS[#<name>")
        self.pos += 1
        return lambda ctx: 1.0 if ctx.exists(name) else 0.0

    # ------------------------------------------------------------ expressions
    def operator(self) -> str:
        m = _OP_RE.match(self.text, self.pos)
        if m is None:
            self.fail("unknown operation or missing ']'")
        self.pos = m.end()
        return m.group(0)

    def bracketed(self) -> Value:
        """``[ value (op value)* ]`` with LinuxCNC's precedence, left to right."""
        self.pos += 1  # '['
        values = [self.value()]
        ops = []
        while True:
            op = self.operator()
            prec = 1 if op == "]" else BINARY[op][0]
            while ops and BINARY[ops[-1]][0] >= prec:
                b, a = values.pop(), values.pop()
                values.append(_binary(ops.pop(), a, b))
            if op == "]":
                return values[0]
            ops.append(op)
            values.append(self.value())


def _fold(fn, *args) -> Value:
    """Evaluate now when every argument is a constant (errors then surface at read)."""
    if all(a.__class__ is float for a in args):
        return fn(None)
    return fn


def _binary(op: str, a: Value, b: Value) -> Value:
    fn = BINARY[op][1]
    return _fold(lambda ctx: _finite(fn(evaluate(a, ctx), evaluate(b, ctx))), a, b)
