"""Units at the border: jerkpost works in mm and s inside; G-code and machine files may be
in inches (G20, ``LINEAR_UNITS = inch``), and G-code feeds are per minute."""

#: millimetres per inch (exact, by definition)
MM_PER_INCH = 25.4

#: length of one program or machine unit, in mm
LENGTH_SCALE = {"mm": 1.0, "inch": MM_PER_INCH}
