"""The tracker's own measure of its fit: where the tracked mesh's silhouettes and the
observed ones disagree, without ground truth.

Both silhouettes are compared on a coarse grid per camera whose cells are half the
template's median edge long at the subject's depth: the mesh's silhouette is its
vertices' cells closed over the gaps between them, and only disagreements wider than a
few cells count (the XOR of the two, opened), so a mesh that fits scores about zero
whatever the grid's rounding, and a limb out of place scores the share of the
silhouette it misses or adds.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# Cells per template edge, and the structuring element (cells) that closes the mesh's
# silhouette over the gaps between its vertices and opens away the thin disagreements.
_CELLS_PER_EDGE = 2.0
_KERNEL = np.ones((5, 5), dtype=np.uint8)


@dataclass(frozen=True)
class SilhouetteGrid:
    """A frame's observed silhouettes on a coarse grid, for :func:`misfit`.

    Attributes
    ----------
    cameras : list of cagetrack.capture.cameras.Camera
        The cameras whose silhouette is not empty.
    cells : (v,) float64
        Pixels per cell in each.
    masks : list of (h_k, w_k) bool
        The observed silhouettes on the grid.
    """

    cameras: list
    cells: np.ndarray
    masks: list

    @classmethod
    def build(cls, masks: list[np.ndarray], cameras: list, *, edge: float,
              reference: np.ndarray) -> "SilhouetteGrid":
        """From the silhouettes (height, width) bool of ``cameras``, for a template of
        median edge length ``edge`` (scene units) whose vertices ``reference`` (m, 3) are
        at the subject's distance."""
        kept, cells, grids = [], [], []
        for mask, camera in zip(masks, cameras):
            if not mask.any():
                continue
            depth = float(np.median(camera.depth(reference)))
            cell = max(1.0, edge * camera.K[0, 0] / (_CELLS_PER_EDGE * depth))
            size = (int(np.ceil(mask.shape[1] / cell)), int(np.ceil(mask.shape[0] / cell)))
            grid = cv2.resize(mask.astype(np.float32), size, interpolation=cv2.INTER_AREA)
            kept.append(camera)
            cells.append(cell)
            grids.append(grid >= 0.5)
        return cls(cameras=kept, cells=np.array(cells), masks=grids)


def misfit(grid: SilhouetteGrid, vertices: np.ndarray) -> np.ndarray:
    """Per camera, the share of the observed silhouette where the mesh's disagrees.

    Parameters
    ----------
    grid : SilhouetteGrid
    vertices : (m, 3) float array, scene units
        The tracked mesh's vertices.

    Returns
    -------
    (v,) float64, >= 0: the opened disagreement's cells over the observed silhouette's
    cells, one per camera of the grid (0: they agree to a few cells).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    out = np.empty(len(grid.cameras))
    for k, (camera, cell, observed) in enumerate(zip(grid.cameras, grid.cells, grid.masks)):
        h, w = observed.shape
        uv = np.floor(camera.project(vertices) / cell)
        ok = (camera.depth(vertices) > 0) & np.isfinite(uv).all(axis=1)
        ok &= (uv[:, 0] >= 0) & (uv[:, 1] >= 0) & (uv[:, 0] < w) & (uv[:, 1] < h)
        mesh = np.zeros((h, w), dtype=np.uint8)
        mesh[uv[ok, 1].astype(np.intp), uv[ok, 0].astype(np.intp)] = 1
        mesh = cv2.morphologyEx(mesh, cv2.MORPH_CLOSE, _KERNEL).astype(bool)
        differ = cv2.morphologyEx((mesh ^ observed).astype(np.uint8), cv2.MORPH_OPEN, _KERNEL)
        out[k] = np.count_nonzero(differ) / max(np.count_nonzero(observed), 1)
    return out
