"""Named code tables of LinuxCNC's RS274/NGC (interp_internal.hh modal groups) and the
small helpers that name codes in messages."""

from __future__ import annotations

import math

from ..units import MM_PER_INCH  # noqa: F401  (re-exported: the tables are in mm)
#: LinuxCNC CENTER_ARC_RADIUS_TOLERANCE_{MM,INCH}, in mm
ARC_ABS_TOL_MM = {"mm": 2 * 0.01 * math.sqrt(2.0), "inch": 2 * 0.001 * math.sqrt(2.0) * MM_PER_INCH}
#: LinuxCNC SPIRAL_RELATIVE_TOLERANCE
ARC_REL_TOL = 0.001
#: LinuxCNC RADIUS_TOLERANCE_INCH (and its mm equivalent), in mm
RADIUS_TOL_MM = 0.00005 * MM_PER_INCH
#: two plane points closer than this (mm) make an IJK arc a full circle
FULL_CIRCLE_FUZZ = 1e-9

AXES = "XYZ"


class LineError(Exception):
    """A message for the line being read (the reader adds FILE:LINE)."""


AXES = "XYZ"
TWO_PI = 2.0 * math.pi

# G codes (value * 10) -> modal group, as in LinuxCNC (interp_internal.hh)
G_GROUP = {}
for _c in (0, 10, 20, 30, 50, 51, 52, 53, 62, 382, 383, 384, 385, 730, 760, 800,
           810, 820, 830, 840, 850, 860, 870, 880, 890):
    G_GROUP[_c] = "motion"
for _c in (40, 100, 280, 281, 300, 301, 520, 530, 920, 921, 922, 923):
    G_GROUP[_c] = "nonmodal"
G_GROUP.update({170: "plane", 180: "plane", 190: "plane",
                 900: "distance", 910: "distance", 901: "arc_distance", 911: "arc_distance",
                 930: "feed_mode", 940: "feed_mode", 200: "units", 210: "units",
                 400: "cutter", 430: "tool_length", 431: "tool_length", 432: "tool_length",
                 490: "tool_length", 980: "retract", 990: "retract",
                 610: "control", 611: "control", 640: "control",
                 960: "spindle_mode", 970: "spindle_mode", 80: "lathe"})
for _c in (540, 550, 560, 570, 580, 590, 591, 592, 593):
    G_GROUP[_c] = "wcs"

G_REFUSED = {
    410: "cutter radius compensation (G41) is not supported",
    420: "cutter radius compensation (G42) is not supported",
    411: "dynamic cutter radius compensation (G41.1) is not supported",
    421: "dynamic cutter radius compensation (G42.1) is not supported",
    680: "coordinate rotation G68 is not LinuxCNC G-code (use G10 L2 R)",
    690: "coordinate rotation G69 is not LinuxCNC G-code (use G10 L2 R0)",
    150: "polar coordinates (G15) are not supported",
    160: "polar coordinates (G16) are not supported",
    950: "feed per revolution (G95) is not supported",
    330: "spindle-synchronised motion (G33) is not supported",
    760: "threading cycle G76 is not supported (spindle-synchronised motion)",
    840: "tapping cycle G84 is not supported (its feed is tied to the spindle)",
    331: "rigid tapping (G33.1) is not supported",
    70: "lathe diameter mode (G7) is not supported",
    171: "plane G17.1 (UV axes) is not supported",
    181: "plane G18.1 (UW axes) is not supported",
    191: "plane G19.1 (VW axes) is not supported",
    740: "G74 is not supported",
}

CANNED = {730, 760, 810, 820, 830, 840, 850, 860, 870, 880, 890}

# M codes -> (group, kind): kind "stop" before motion, "after" after motion, "mode"
M_GROUP = {0: ("stop", "after"), 1: ("stop", "after"), 2: ("stop", "after"),
            30: ("stop", "after"), 60: ("stop", "after"),
            3: ("spindle", "stop"), 4: ("spindle", "stop"), 5: ("spindle", "stop"),
            19: ("spindle", "stop"), 6: ("toolchange", "stop"), 61: ("toolchange", "stop"),
            7: ("coolant", "stop"), 8: ("coolant", "stop"), 9: ("coolant", "stop"),
            48: ("override", "mode"), 49: ("override", "mode"), 50: ("override", "mode"),
            51: ("override", "mode"), 52: ("override", "mode"), 53: ("override", "mode")}
for _c in range(62, 69):
    M_GROUP[_c] = ("io", "stop")
for _c in range(100, 200):
    M_GROUP[_c] = ("user", "stop")
M_REFUSED = {98: "subroutine call M98 is not supported",
              99: "subroutine return M99 is not supported",
              70: "modal state save/restore (M70) is not supported",
              71: "modal state save/restore (M71) is not supported",
              72: "modal state save/restore (M72) is not supported",
              73: "modal state save/restore (M73) is not supported"}

LETTER_REFUSED = {c: f"axis {c} is not supported (jerkpost reads X Y Z only)" for c in "ABCUVW"}
LETTER_REFUSED["D"] = "D word is not supported (cutter compensation is refused)"
LETTER_REFUSED["E"] = "E word is not supported"

WCS_NAMES = {540: "G54", 550: "G55", 560: "G56", 570: "G57", 580: "G58", 590: "G59",
              591: "G59.1", 592: "G59.2", 593: "G59.3"}
WCS_INDEX = {name: i + 1 for i, name in enumerate(WCS_NAMES.values())}



def gname(code: int) -> str:
    return f"G{code // 10}" if code % 10 == 0 else f"G{code // 10}.{code % 10}"


def fmt(v: float) -> str:
    return f"{v:.4f}"
