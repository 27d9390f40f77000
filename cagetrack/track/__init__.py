"""Tracking without correspondences: every frame's cage from the observations.

May import: cagetrack.errors, io, geom, capture, coords, cage, rig, fit, score.
"""

from cagetrack.track.contours import Contours, contour_views
from cagetrack.track.correspondences import Cloud
from cagetrack.track.options import Level, TrackOptions, auto_temporal_shape
from cagetrack.track.reconstruction import KINDS, KindDecision, classify
from cagetrack.track.tracker import Frame, FrameResult, Tracker

__all__ = ["KINDS", "Cloud", "Contours", "Frame", "FrameResult", "KindDecision", "Level",
           "TrackOptions", "Tracker", "auto_temporal_shape", "classify", "contour_views"]
