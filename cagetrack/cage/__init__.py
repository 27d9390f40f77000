"""The cage: built around the template (alpha wrap, motion-aware simplification, LP
clearance fit, passing between parts that part in the motion or are far apart along the
surface, of the template's genus), checked, stored.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "build": ["build_cage", "build_sequence_cage"],
    "check": ["bridged_pairs", "check_cage"],
    "contacts": ["nearest_across", "surface_contacts"],
    "gaps": ["local_clearance"],
    "motion": [
        "limb_contacts", "motion_frames", "motion_nonrigidity", "parting_pairs",
    ],
    "refine": ["edge_folds", "face_angles", "refine_positions", "shape_guarded"],
    "store": ["read_cage_parameters", "read_cages", "write_cages"],
    "topology": ["surface_topology"],
})
