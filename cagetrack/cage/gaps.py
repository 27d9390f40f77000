"""Where the cage passes between two parts of the model that are close but must stay apart.

Two ways of finding them: given the frames, the pairs that are close in the reference pose
and part in the sequence (:class:`PartingGaps`); without, the pairs close in space and far
apart along the surface (:class:`ContactGaps`). Each gives the clearance every model
vertex keeps (:func:`local_clearance`), the wrap's offset, and the model with its gaps
opened so the alpha-wrap ball passes between the two sides.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from cagetrack.cage.clearance import _GAP_KEEP
from cagetrack.cage.contacts import nearest_across, surface_contacts
from cagetrack.cage.motion import parting_pairs
from cagetrack.geom.kdtree import KDTree
from cagetrack.geom.mesh import unique_edges

# Wrap offset, fraction of the clearance; the fit adds the rest where the coarse cage cuts
# inside.
OFFSET = 0.5
# Given the frames, where two parts part (parting_pairs), the cage passes between them:
# a model vertex keeps _PARTING_SHARE of the distance to the nearest vertex it parts from
# as clearance, the full clearance at most and _PARTING_FLOOR of it at least.
_PARTING_SHARE = 1.0 / 3.0
_PARTING_FLOOR = 0.25
# From the model alone, where two parts far apart along the surface come close
# (surface_contacts), two cage sheets lie in the gap g, kept _GAP_KEEP of the clearance
# apart by the fit (s); each side keeps _ROOM_SHARE of half the room left, (g - s) / 2, as
# clearance, between _CONTACT_FLOOR of the clearance and all of it. Gaps whose share would
# be under that floor are not opened and stay bridged: the body itself almost touches.
_ROOM_SHARE = 0.5
_CONTACT_FLOOR = 0.1


def local_clearance(vertices: np.ndarray, faces: np.ndarray, frames: np.ndarray | None,
                    clearance: float) -> np.ndarray:
    """The clearance each model vertex gets: less where the cage passes between two parts.

    Parameters
    ----------
    vertices : (m, 3) float64 array
        Reference pose, model units.
    faces : (f, 3) int64 array
        Its triangles, outward-oriented.
    frames : (t, m, 3) float64 array or None
        The sequence, in correspondence; None for the model alone.
    clearance : float
        The clearance elsewhere, model units.

    Returns
    -------
    (m,) float64 array, model units
        Given frames, a third of the distance to the nearest vertex the vertex parts from
        (:func:`~cagetrack.cage.motion.parting_pairs`), between a quarter of
        ``clearance`` and ``clearance``. Without, across a gap g to a part far apart
        along the surface (:func:`~cagetrack.cage.contacts.surface_contacts`; the gap
        between the surfaces, the smaller of the two ends'), a quarter of the room two
        cage sheets half ``clearance`` apart leave, ``(g - clearance / 2) / 4``, between
        a tenth of ``clearance`` and ``clearance``. ``clearance`` elsewhere.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if frames is None:
        return ContactGaps(vertices, faces, clearance, 0.0).local
    return PartingGaps(vertices, faces, np.asarray(frames, dtype=np.float64), clearance).local


class PartingGaps:
    """How a cage built for a sequence passes between the parts that move apart.

    Pairs of :func:`~cagetrack.cage.motion.parting_pairs`. ``local`` (m,) and ``offset``
    are the model vertices' clearances (:func:`local_clearance`) and the wrap's offset,
    half the least of them, model units.
    """

    def __init__(self, vertices, faces, frames, clearance):
        self.vertices, self.faces, self.frames = vertices, faces, frames
        pairs, gaps = parting_pairs(vertices, frames, clearance / _PARTING_SHARE)
        self.local = np.clip(_PARTING_SHARE * _least(vertices.shape[0], pairs, gaps),
                             _PARTING_FLOOR * clearance, clearance)
        self.offset = OFFSET * float(self.local.min())

    def opened(self, width):
        """The model with every parting gap narrower than ``width`` widened to it, (m, 3).

        Each end of a pair moves away from the other by half the shortfall (the mean over
        its pairs), so the wrap ball passes between the two sides; the fit then clears
        the real model.
        """
        pairs, gaps = parting_pairs(self.vertices, self.frames, width)
        pairs, gaps = pairs[gaps > 0], gaps[gaps > 0]      # coincident ends: no direction
        unit = (self.vertices[pairs[:, 0]] - self.vertices[pairs[:, 1]]) / gaps[:, None]
        push = 0.5 * (width - gaps)[:, None] * unit                              # (p, 3)
        total = np.zeros_like(self.vertices)
        count = np.zeros(self.vertices.shape[0])
        np.add.at(total, pairs[:, 0], push)
        np.add.at(total, pairs[:, 1], -push)
        np.add.at(count, pairs.ravel(), 1.0)
        return self.vertices + total / np.maximum(count, 1.0)[:, None]

    def contacts(self, radius):
        """Where the model comes close to itself, far apart along the surface, closer than
        ``radius`` (:func:`~cagetrack.cage.contacts.surface_contacts`)."""
        return surface_contacts(self.vertices, self.faces, radius)

    def may_part(self, joins, wanted, got):
        """Whether a later attempt may give the model's topology: here, always."""
        return True


class ContactGaps:
    """How a cage built from the model alone passes between parts far apart along it.

    Pairs of :func:`~cagetrack.cage.contacts.surface_contacts`, found once, as far apart
    as the clearance or the opening ``width`` asks for, and again if a wider opening
    needs them. ``local`` (m,) and ``offset`` are the model vertices' clearances
    (:func:`local_clearance`) and the wrap's offset, half ``clearance``, model units.
    """

    def __init__(self, vertices, faces, clearance, width):
        self.vertices, self.faces, self.clearance = vertices, faces, clearance
        self._full = _GAP_KEEP * clearance + 2 * clearance / _ROOM_SHARE  # local = clearance
        self._reach = 0.0
        self._find(max(self._full, width))
        self.local = np.clip(self._room(self._across(self._full)[0]),
                             _CONTACT_FLOOR * clearance, clearance)
        self.offset = OFFSET * clearance

    def _find(self, radius):
        if radius > self._reach:
            self._pairs, self._gaps = surface_contacts(self.vertices, self.faces, radius)
            self._reach = radius

    def _room(self, gaps):
        """Each side's share of the room two cage sheets leave in gaps, model units."""
        return _ROOM_SHARE * 0.5 * (gaps - _GAP_KEEP * self.clearance)

    def _across(self, radius):
        """Per vertex the gap across the contacts closer than ``radius``, and the nearest
        point on the other side: (m,) float64 (``inf`` for none) and (m, 3).

        The gap of a pair is the smaller of its two ends' distances to the other side
        (:func:`~cagetrack.cage.contacts.nearest_across`), and a vertex's the least of
        its pairs': both sides of a gap then leave each other the same room.
        """
        pairs, _ = self.contacts(radius)
        across, nearest = nearest_across(self.vertices, self.faces, pairs)
        shared = np.minimum(across[pairs[:, 0]], across[pairs[:, 1]])
        return _least(self.vertices.shape[0], pairs, shared), nearest

    def opened(self, width):
        """The model with every gap narrower than ``width`` that the cage passes widened
        to it, (m, 3).

        Each vertex across such a gap moves away from the nearest point on the other side
        by half the shortfall, so the wrap ball passes between the two sides; the fit
        then clears the real model.
        """
        gaps, nearest = self._across(width)
        moved = self.vertices.copy()
        push = np.flatnonzero((self._room(gaps) >= _CONTACT_FLOOR * self.clearance)
                              & (gaps < width))
        away = (moved[push] - nearest[push]) / gaps[push, None]
        moved[push] += 0.5 * (width - gaps[push])[:, None] * away
        return moved

    def contacts(self, radius):
        """The contacts closer than ``radius``: (p, 2) int64 pairs, (p,) float64 distances."""
        self._find(radius)
        near = self._gaps <= radius
        return self._pairs[near], self._gaps[near]

    def may_part(self, joins, wanted, got):
        """Whether a later attempt may give the model's topology after one that did not.

        A cage that fills a hole (too few handles, too many components) may, with a
        smaller ball. One that joins parts may only if some place where it does lets the
        cage pass everywhere: a group of bridged pairs (``joins``, of
        :func:`~cagetrack.cage.build._bridged`;
        midpoints within two median edges of each other) in all of whose gaps two
        sheets fit. Where one of them is narrower, the wrap stays joined whatever the
        opening.
        """
        if got["genus"] < wanted["genus"] or got["components"] > wanted["components"]:
            return True
        pairs, _ = joins
        if len(pairs) == 0:
            return False
        across, _ = nearest_across(self.vertices, self.faces, pairs)
        shared = np.minimum(across[pairs[:, 0]], across[pairs[:, 1]])
        narrow = self._room(shared) < _CONTACT_FLOOR * self.clearance
        edges = unique_edges(self.faces)
        link = 2 * float(np.median(np.linalg.norm(
            self.vertices[edges[:, 0]] - self.vertices[edges[:, 1]], axis=1)))
        near = KDTree(self.vertices[pairs].mean(axis=1)).query_pairs(link)
        count, group = connected_components(
            coo_matrix((np.ones(len(near)), (near[:, 0], near[:, 1])),
                       shape=(len(pairs),) * 2), directed=False)
        return bool(count > np.unique(group[narrow]).size)


def _least(count, pairs, values):
    """Per vertex the least of ``values`` (p,) over the ``pairs`` (p, 2) it is in, (count,)
    float64; ``inf`` for a vertex in none."""
    least = np.full(count, np.inf)
    for side in (0, 1):
        np.minimum.at(least, pairs[:, side], values)
    return least

