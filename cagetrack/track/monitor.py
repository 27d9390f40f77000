"""The tracker's own measure of its fit: where the tracked mesh's silhouettes and the
observed ones disagree, without ground truth.

Both silhouettes are compared on a coarse grid per camera whose cells are half the
template's median edge long at the subject's depth: the mesh's silhouette is its
vertices' cells closed over the gaps between them, and only disagreements wider than a
few cells count (the XOR of the two, opened), so a mesh that fits scores about zero
whatever the grid's rounding, and a limb out of place scores the share of the
silhouette it misses or adds. Only the cells around the two silhouettes are compared.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

# Cells per template edge, and the structuring element (cells) that closes the mesh's
# silhouette over the gaps between its vertices and opens away the thin disagreements.
_CELLS_PER_EDGE = 2.0
_KERNEL = np.ones((5, 5), dtype=np.uint8)
_PAD = 2 * _KERNEL.shape[0]          # cells around the silhouettes' boxes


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
    boxes : (v, 4) int64
        Each silhouette's cells' bounding box: first row, first column, last row, last
        column.
    areas : (v,) int64
        Each silhouette's cells.
    """

    cameras: list
    cells: np.ndarray
    masks: list
    boxes: np.ndarray
    areas: np.ndarray

    @classmethod
    def build(cls, masks: list[np.ndarray], cameras: list, *, edge: float,
              reference: np.ndarray) -> "SilhouetteGrid":
        """From the silhouettes (height, width) bool of ``cameras``, for a template of
        median edge length ``edge`` (scene units) whose vertices ``reference`` (m, 3) are
        at the subject's distance."""
        kept, cells, grids, boxes = [], [], [], []
        for mask, camera in zip(masks, cameras):
            if not mask.any():
                continue
            depth = float(np.median(camera.depth(reference)))
            cell = max(1.0, edge * camera.K[0, 0] / (_CELLS_PER_EDGE * depth))
            size = (int(np.ceil(mask.shape[1] / cell)), int(np.ceil(mask.shape[0] / cell)))
            grid = cv2.resize(mask.view(np.uint8) * np.uint8(255), size,
                              interpolation=cv2.INTER_AREA) >= 128
            rows, cols = np.flatnonzero(grid.any(axis=1)), np.flatnonzero(grid.any(axis=0))
            if not rows.size:
                continue
            kept.append(camera)
            cells.append(cell)
            grids.append(grid)
            boxes.append((rows[0], cols[0], rows[-1], cols[-1]))
        return cls(cameras=kept, cells=np.array(cells), masks=grids,
                   boxes=np.array(boxes, dtype=np.int64).reshape(-1, 4),
                   areas=np.array([np.count_nonzero(g) for g in grids], dtype=np.int64))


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
    out = np.empty(len(grid.cameras))
    for k, (cells, observed) in enumerate(zip(_projected_cells(grid, vertices), grid.masks)):
        row, col = cells
        h, w = observed.shape
        # Both silhouettes' box, padded so that the closing and opening see its edges.
        r0, c0, r1, c1 = grid.boxes[k]
        if row.size:
            r0, c0 = min(r0, row.min()), min(c0, col.min())
            r1, c1 = max(r1, row.max()), max(c1, col.max())
        r0, c0 = max(r0 - _PAD, 0), max(c0 - _PAD, 0)
        r1, c1 = min(r1 + _PAD + 1, h), min(c1 + _PAD + 1, w)
        mesh = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
        mesh[row - r0, col - c0] = 1
        mesh = cv2.morphologyEx(mesh, cv2.MORPH_CLOSE, _KERNEL)
        seen = observed[r0:r1, c0:c1]
        differ = cv2.morphologyEx(mesh ^ seen.view(np.uint8), cv2.MORPH_OPEN, _KERNEL)
        out[k] = np.count_nonzero(differ) / grid.areas[k]
    return out


def _projected_cells(grid: SilhouetteGrid, vertices: np.ndarray):
    """Each camera's grid cells (rows, columns: intp arrays) of the vertices (m, 3) in
    front of it and inside its image; the pinhole cameras in one matrix product."""
    v = np.asarray(vertices, dtype=np.float64)
    pinhole = [k for k, c in enumerate(grid.cameras) if not c.dist.any()]
    stacked = np.concatenate([grid.cameras[k].P for k in pinhole]) if pinhole else None
    h = (stacked[:, :3] @ v.T + stacked[:, 3:]).reshape(len(pinhole), 3, -1) \
        if pinhole else None
    at = {k: i for i, k in enumerate(pinhole)}
    for k, (camera, cell, observed) in enumerate(zip(grid.cameras, grid.cells, grid.masks)):
        if k in at:
            depth = h[at[k], 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                uv = h[at[k], :2] / (depth * cell)
        else:
            depth = camera.depth(v)
            uv = (camera.project(v) / cell).T
        rows, cols = observed.shape
        ok = (depth > 0) & (uv[0] >= 0) & (uv[1] >= 0) & (uv[0] < cols) & (uv[1] < rows)
        yield uv[1, ok].astype(np.intp), uv[0, ok].astype(np.intp)
