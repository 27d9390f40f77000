"""The cage: built around the template (alpha wrap, motion-aware simplification, LP
clearance fit), checked, stored.

May import: cagetrack.errors, io, geom, capture, coords.
"""
