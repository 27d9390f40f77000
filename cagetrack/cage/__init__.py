"""The cage: built around the template (alpha wrap, motion-aware simplification, LP
clearance fit, passing between parts that part in the motion or are far apart along the
surface, of the template's genus), checked, stored.

May import: cagetrack.errors, io, geom, capture, coords.
"""
