"""A small animated rig written in every export form, for the rig export tests."""

import numpy as np
from scipy.spatial.transform import Rotation

from cagetrack.coords.deform import deform
from cagetrack.export.bundle import write_bundle
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.rig.skin import skin_weights

# Frame numbers with a gap (13 is missing) and a first frame that is not 0 or 1.
FRAMES = np.array([10, 11, 12, 14, 15, 16, 17, 18])
FPS = 25.0


def bending_cages(rig, frames=FRAMES):
    """The rest cage bending about z at its middle (the +x half turns up to 40 degrees)
    while the whole moves and turns: a motion no affine map of the cage follows."""
    rest = rig.cage_vertices
    centre = rest.mean(axis=0)
    diag = bbox_diagonal(rig.template_vertices)
    cages = []
    for i, _ in enumerate(frames):
        t = i / max(1, len(frames) - 1)
        local = rest - centre
        bent = local.copy()
        right = local[:, 0] > 0
        bend = Rotation.from_rotvec([0.0, 0.0, np.radians(40.0 * t)])
        bent[right] = bend.apply(local[right])
        turn = Rotation.from_rotvec(np.radians(20.0 * t) * np.array([0.0, 0.96, 0.28]))
        cages.append(turn.apply(bent) + centre + t * 0.1 * diag * np.array([1.0, 0.5, 0.2]))
    return np.stack(cages)


def write_scene(folder, rig, *, weights=6, up="y", units="m", frames=FRAMES, fps=FPS):
    """Write ``rig`` bending (:func:`bending_cages`) as the export does, into ``folder``.

    Returns
    -------
    dict
        The four paths (``animation``, ``usd``, ``usd_rig``, ``glb``), ``frames``,
        ``cages`` (F, n, 3), ``full`` (F, m, 3) = ``H @ cages``, the skin as ``indices``
        and ``skin`` (m, k), and the skin's stated error ``rms`` and ``max``.
    """
    cages = bending_cages(rig, frames)
    paths = {"animation": folder / "cage_animation.h5", "usd": folder / "cage_animation.usd",
             "usd_rig": folder / "cage_rig.usda", "glb": folder / "cage_rig.glb"}
    made = write_bundle(rig, frames, cages, **paths, weights=weights, fps=fps, name="box",
                        units=units, up=up)
    indices, skin = skin_weights(rig.weights, weights,
                                 np.concatenate([rig.cage_vertices[None], cages]))
    return {**paths, "frames": frames, "cages": cages, "full": deform(rig.weights, cages),
            "indices": indices, "skin": skin, "rms": made["rms"], "max": made["max"]}
