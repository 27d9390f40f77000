"""The run's summary (summary.json), the HTML report and the browser player.

May import: every lower layer (errors, io, geom, capture, synth, coords, cage, rig, fit,
score, track, export).
"""
