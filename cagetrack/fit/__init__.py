"""The fit of the paper's eq. 3: the constrained vertices S, the cage Laplacian prior
(rotation-aware), the weight, robust and temporal variants; fit/solver.h5.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "constraints": [
        "PER_CAGE_VERTEX", "constraint_count", "even_order", "farthest_points",
        "read_constraint_list", "select_constraints",
    ],
    "placement": ["STRATEGIES", "WORST_SHARE", "adaptive_constraints"],
    "robust": ["LOSSES", "huber_weights", "residual_scale"],
    "solver": [
        "CageFitter", "FitOptions", "effective_weight", "fit_frames", "read_solver",
        "write_solver",
    ],
    "temporal": ["halo", "smooth_in_time", "window"],
    "weight": ["CANDIDATES", "choose_weight", "heldout_rms", "loo_rms"],
})
