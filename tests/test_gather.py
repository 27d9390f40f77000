"""What the report gathers from a run's files (cagetrack.report.gather)."""

import numpy as np

from cagetrack.cage.store import write_cages
from cagetrack.report.gather import tracking_parameters


def test_tracking_parameters_over_the_chunks(tmp_path):
    options = {"samples": 10, "loss_factor": 3.0}
    chunks = [([0, 1, 2], {"lost": [False, True, True], "reliable": [True, True, False],
                           "fit": [0.01, 0.02, 0.03], "options": options,
                           "reconstruction": {"kind": "surface", "source": "setting"}}),
              ([3, 4], {"lost": [True, False], "reliable": [False, True],
                        "options": {"samples": 99}})]
    paths = []
    for i, (frames, params) in enumerate(chunks):
        paths.append(tmp_path / f"cages_{i}.h5")
        write_cages(paths[-1], frames, np.zeros((len(frames), 4, 3)), params)
    fit, misfits = tracking_parameters(paths)
    assert fit == {"mode": "track", **options,
                   "reconstruction": {"kind": "surface", "source": "setting"},
                   "lost_frames": [1, 2, 3], "recovered_frames": [1],
                   "unrecovered_frames": [2, 3]}
    assert misfits == {0: 0.01, 1: 0.02, 2: 0.03, 3: None, 4: None}
