"""Everything jerkpost writes: the program on one clock (:mod:`.timeline`), the stream
(:mod:`.stream_writer`), re-fed G-code (:mod:`.gcode_writer`), the report
(:mod:`.report`) and the plot (:mod:`.plot`)."""
