"""Dense micro-segment programs written for the tests: 3-D rasters of short G1 steps
with frequent 90 and 180 degree turns, the kind of program CAM writes and on which a
greedy pass stalls."""

from __future__ import annotations

import numpy as np


def raster_gcode(rows: int = 4, row_length: float = 5.0, step: float = 0.1, pitch: float = 0.5,
                 depth: float = 0.3, feed_mm_min: float = 3000.0, seed: int = 0) -> str:
    """A zig-zag raster in X (rows ``row_length`` mm long, ``pitch`` apart in Y) of G1
    steps of about ``step`` mm (jittered by +-30 %, seeded), with Z following a
    smooth bump of amplitude ``depth``; each row end turns 90 degrees twice (a 180
    degree reversal in two corners)."""
    rng = np.random.default_rng(seed)
    lines = ["G21 G90 G64 P0.01", "G0 X0 Y0 Z1", "G1 Z0 F600", f"G1 X0 Y0 F{feed_mm_min:g}"]
    y = 0.0
    for r in range(rows):
        n = max(2, int(round(row_length / step)))
        dx = rng.uniform(0.7, 1.3, n)
        xs = np.cumsum(dx) / np.sum(dx) * row_length
        if r % 2:
            xs = row_length - xs
        for x in xs:
            z = depth * np.sin(np.pi * x / row_length) * np.cos(np.pi * y / (pitch * rows))
            lines.append(f"G1 X{x:.4f} Y{y:.4f} Z{z:.4f}")
        if r < rows - 1:
            y += pitch
            lines.append(f"G1 Y{y:.4f}")
    lines += ["G0 Z1", "M2"]
    return "\n".join(lines) + "\n"


def profile_raster_gcode(rows: int = 3, length: float = 3.0, seed: int = 0) -> str:
    """A raster in inches (G20) as CAM writes a profile pass: rows ``length`` in
    long in X of G1 steps of 0.005-0.03 in (seeded), Z following a bowl with a ripple,
    every coordinate rounded to 4 decimals (the rounding puts a small slope change at
    nearly every block), rows 0.04 in apart in Y; blended (G64 P0.001), so the
    whole raster is one segment whose speed dips every few blocks."""
    rng = np.random.default_rng(seed)
    lines = ["G20 G90 G64 P0.001", "G0 X0 Y0 Z0.1", "G1 Z0 F40", "G1 X0 Y0 F1000"]
    y = 0.0
    for r in range(rows):
        xs = np.cumsum(rng.uniform(0.005, 0.03, int(length / 0.0175)))
        xs = xs[xs < length]
        if r % 2:
            xs = length - xs
        for x in xs:
            z = -0.2 * np.sin(np.pi * x / length) - 0.03 * np.sin(11 * x + r)
            lines.append(f"G1 X{x:.4f} Z{z:.4f}")
        y += 0.04
        lines.append(f"G1 Y{y:.4f}")
    lines += ["G0 Z0.1", "M2"]
    return "\n".join(lines) + "\n"
