"""Build a coarse cage around a closed model mesh.

Savoye & Franco ask for a cage "topologically similar to the enclosed object": where the
body has a gap (between the legs, between an arm and the torso) the cage must have one
too, or the two sides share cage vertices and move together. Recipe:

1. Wrap the model in an offset surface with CGAL's alpha wrap (through MeshLab; closed,
   2-manifold and free of self-intersections by construction). The carving ball is small
   (radius 1 % of the bounding-box diagonal) and the offset at most half the clearance,
   so the wrap fills creases and contacts but follows the body into every gap wider than
   about the ball's diameter.
2. Simplify the wrap to the target vertex count with topology-preserving quadric edge
   collapse. Given the capture's frames, each vertex's quadric is weighted by how far its
   neighbourhood is from moving rigidly over the sequence: joints, and places where two
   limbs that move apart pass close by, keep more cage vertices; rigid segments fewer.
   A few weighting strengths are tried and the cage whose coordinates best span the
   frames is kept (:mod:`cagetrack.cage.wrap`).
3. Fit: move the cage vertices, by a sequence of small linear programmes, the least (in
   L1) that puts every model vertex inside with its clearance, with linearized
   constraints that keep nearby, non-adjacent parts of the cage (vertex-face and
   edge-edge pairs) apart; a step that still makes the cage cross itself is halved for
   the vertices involved (:mod:`cagetrack.cage.clearance`).
4. Given the frames, move the fitted cage's vertices (each within 0.3 of its shortest
   edge per axis, and no sliver or crease worse than the decimated cage's worst) to lower
   the subspace residual of the frames, with mean value coordinates of template points
   as the proxy (:mod:`cagetrack.cage.refine`), then fit the clearance again: quadrics
   place the vertices for the surface, not for the motion.

The cage passes between two parts of the body that are close in the model but must stay
apart, on two sheets, so that the gap is opened before wrapping (each side moved back by
half the shortfall from the smallest ball's diameter plus the offsets, so the ball passes
between them) and the model vertices there keep only a share of the gap as clearance;
the fit then clears the real model (:mod:`cagetrack.cage.gaps`). Which parts, and how:

- given the frames, pairs that are close in the reference pose and part in the sequence
  (the legs below the crotch: :func:`~cagetrack.cage.motion.parting_pairs`); a vertex
  keeps a third of the distance to the nearest vertex it parts from (at least a quarter
  of the clearance), the offset is half the least clearance, and each end of a pair
  moves away from the other by the mean over its pairs;
- without them, pairs that are close in space, face each other and are far apart along
  the surface (an arm hanging beside the body, a hand on the hip:
  :func:`~cagetrack.cage.contacts.surface_contacts`); the gap is measured between the
  surfaces (:func:`~cagetrack.cage.contacts.nearest_across`), each side keeps a quarter
  of the room that two sheets half the clearance apart leave (at least a tenth of the
  clearance), gaps narrower than that stay bridged, the offset is half the clearance,
  and each vertex moves away from the nearest point on the other side: gaps down to 0.9
  clearances (0.45 % of the diagonal by default) are passed.

A cage must have the model's topology (:func:`~cagetrack.cage.topology.surface_topology`:
components and genus): a handle the model does not have joins two of its parts. Attempts
in turn, until one gives a valid cage of the model's topology: larger balls when the fit
cannot clear the model (they bridge the narrowest gaps), then, when a cage had the wrong
topology, a wider opening and a smaller ball, unless where it joins parts the gap is too
narrow for two sheets. If none does, the error says where the cage joins the model's
parts. The result is validated with :func:`cagetrack.cage.check.check_cage` before it is
returned.
"""

from __future__ import annotations

import logging
import os

import numpy as np

from cagetrack import settings
from cagetrack.cage.check import bridged_pairs, check_cage
from cagetrack.cage.clearance import (_VERTEX_TOLERANCE, _fit_clearance, _guarded,
                                      _shortest_edges)
from cagetrack.cage.gaps import OFFSET, ContactGaps, PartingGaps
from cagetrack.cage.gaps import local_clearance  # noqa: F401 (cagetrack.cage.build's name)
from cagetrack.cage.motion import (checked_sequence, limb_contacts, motion_frames,
                                   motion_nonrigidity)
from cagetrack.cage.refine import refine_positions, shape_guarded
from cagetrack.cage.topology import surface_topology
from cagetrack.cage.wrap import coarse_cage
from cagetrack.errors import InputError

log = logging.getLogger(__name__)


# Attempts in turn: the alpha-wrap ball's radius (fraction of the bounding-box diagonal)
# and the width gaps are opened to (multiples of the first ball's diameter plus the
# offsets). The first ball keeps limbs apart; the larger ones bridge narrow gaps that a
# cage of the requested size cannot pass through; after a cage of the wrong topology, a
# wider opening and a smaller ball let the wrap through where that one could not.
_ATTEMPTS = ((0.01, 1.0), (0.02, 1.0), (0.03, 1.0), (0.01, 2.0), (0.005, 2.0))
# The workflow's cage settings: the defaults and bounds of target_vertices (vertices),
# clearance (a fraction of the diagonal there), motion (from_motion) and reference.
_SETTINGS = settings.block_defaults("cage")
# The fitted cage's vertices are then moved to lower the frames' residual from span(H)
# (on _REFINE_POINTS template vertices; L-BFGS iterations; each vertex at most
# _REFINE_REACH of its shortest edge per axis, the clearance fit's trust region, so fans do
# not fold): decimation places them by surface quadrics, which know nothing of the motion.
_REFINE_POINTS = 1000
_REFINE_ITERATIONS = 8
_REFINE_REACH = 0.3
# An error names at most _SPOTS places where the cage joins parts, _SPOT_SPACING of the
# diagonal apart at least.
_SPOTS = 3
_SPOT_SPACING = 0.1


def build_cage(vertices: np.ndarray, faces: np.ndarray, *,
               target_vertices: int = _SETTINGS["vertices"],
               clearance: float | None = None, frames: np.ndarray | None = None,
               path: str | os.PathLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Generate a coarse, closed, outward-oriented cage strictly enclosing a model.

    Parameters
    ----------
    vertices : (m, 3) float array
        Model (template) vertex positions, e.g. metres.
    faces : (f, 3) int array
        Zero-based model triangles.
    target_vertices : int, keyword-only
        Wanted cage vertex count (the setting ``cage.vertices``); the result is within
        10 %.
    clearance : float, keyword-only
        Smallest allowed distance from a model vertex to the cage surface, model units,
        less where the cage passes between two parts
        (:func:`~cagetrack.cage.gaps.local_clearance`). Default: the setting
        ``cage.clearance`` times the model's bounding-box diagonal.
    frames : (t, m, 3) float array, keyword-only
        The sequence the cage will animate, in correspondence with ``vertices`` (model
        units; at most 35 evenly spaced frames are used). When given, the cage spends its
        vertices where the motion is least rigid and passes between the parts that move
        apart; without, between the parts that are far apart along the surface.
    path : str or os.PathLike, keyword-only
        The model's file, named in the error when no cage has its topology.

    Returns
    -------
    cage_vertices : (n, 3) float64 array
        Cage positions, model units.
    cage_faces : (k, 3) int64 array
        Zero-based triangles, counter-clockwise seen from outside; as many components
        and of the same genus as the model (unless the model has edges of more than two
        faces, whose genus is not defined).

    Raises
    ------
    ValueError
        On wrongly shaped arrays, out-of-range indices, non-finite positions, a too small
        ``target_vertices`` or a non-positive ``clearance``.
    InputError
        ``"<path>: <problem>"`` if every valid cage had another topology than the model:
        the problem says how and near which model vertices the cage joins parts.
    RuntimeError
        If no valid cage with the requested size and clearance could be made.
    """
    vertices, faces, frames = checked_sequence(vertices, faces, frames)
    settings.check("cage", {"vertices": target_vertices})
    target_vertices = int(target_vertices)
    diag = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    clearance = _SETTINGS["clearance"] * diag if clearance is None else float(clearance)
    if not clearance > 0:
        raise ValueError(f"clearance must be positive, got {clearance!r}")
    # A rigid sequence has zero non-rigidity everywhere: the tiny floor makes its weights
    # uniform instead of 0 / 0.
    residual = None if frames is None else motion_nonrigidity(vertices, frames) + 1e-9 * diag
    separations = _separations(vertices, faces, frames, clearance, diag)
    local, offset = separations.local, separations.offset
    width = 2 * (_ATTEMPTS[0][0] * diag + offset)
    wanted = _model_topology(vertices, faces)
    failures, wrong = [], []
    for alpha, opening in _ATTEMPTS:
        # A larger ball or a narrower opening bridges at least as much as an attempt that
        # already had the wrong topology.
        if any(a <= alpha and o >= opening for a, o, *_ in wrong):
            continue
        model = separations.opened(opening * width)
        cage_v, cage_f = coarse_cage(model, faces, alpha * diag, offset, target_vertices,
                                     residual, vertices, frames)
        attempt = f"alpha {alpha:g}" + (f", opening {opening:g}" if opening != 1 else "")
        joins = None
        try:
            cage_v = _fit_clearance(cage_v, cage_f, vertices, local, clearance)
            report = check_cage(cage_v, cage_f, model_vertices=vertices)
        except InputError as exc:
            failures.append(f"{attempt}: {exc.problem}")
        except RuntimeError as exc:
            failures.append(f"{attempt}: {exc}")
        else:
            got = surface_topology(cage_v, cage_f)
            if abs(report["vertices"] - target_vertices) > _VERTEX_TOLERANCE * target_vertices:
                failures.append(f"{attempt}: {report['vertices']} vertices")
            elif wanted["genus"] is not None and (
                    (got["components"], got["genus"]) != (wanted["components"], wanted["genus"])):
                joins = _bridged(vertices, cage_v, cage_f,
                                 *separations.contacts(opening * width))
                wrong.append((alpha, opening, got, joins))
                failures.append(f"{attempt}: {_topology_text(got)} where the model has "
                                f"{_topology_text(wanted)}")
            else:
                # Refined only once valid: a wrap ball that fails costs no refinement.
                return (cage_v if frames is None else
                        _refined(cage_v, cage_f, vertices, frames, local, clearance)), cage_f
        log.info("cage with %s failed (%s)", attempt, failures[-1].partition(": ")[2])
        if joins is not None and not separations.may_part(joins, wanted, got):
            break
    if wrong:
        _, _, got, joins = wrong[0]
        raise InputError(path, _joined(vertices, wanted, got, joins))
    raise RuntimeError(f"could not build a valid {target_vertices}-vertex cage with clearance "
                       f"{clearance:.4g} ({'; '.join(failures)})")


def build_sequence_cage(template: np.ndarray, faces: np.ndarray, frames: np.ndarray, *,
                        target_vertices: int = _SETTINGS["vertices"],
                        clearance: float | None = None,
                        motion: bool = _SETTINGS["from_motion"],
                        reference: str = _SETTINGS["reference"],
                        path: str | os.PathLike | None = None
                        ) -> tuple[np.ndarray, np.ndarray, int | None, dict]:
    """A cage for a sequence: around the pose whose limbs touch least, weighed by the motion.

    Parameters
    ----------
    template : (m, 3) float array
        Template positions, model units.
    faces : (f, 3) int array
        Zero-based triangles of the template (and of every frame).
    frames : (t, m, 3) float array
        Frames in correspondence with the template, model units: those of
        :func:`motion_frames` suffice.
    target_vertices, clearance, path : keyword-only
        As :func:`build_cage`.
    motion : bool, keyword-only
        Weigh the simplification by the frames' non-rigidity and pass between the parts
        that move apart (:func:`build_cage`'s ``frames``; the setting
        ``cage.from_motion``); False: between the parts far apart along the surface.
    reference : {"auto", "template"}, keyword-only
        Pose the cage is built around: the template, or the template or frame with the
        fewest :func:`limb_contacts` (the template wins ties; the setting
        ``cage.reference``).

    Returns
    -------
    cage_vertices : (n, 3) float64, model units, in the reference pose
    cage_faces : (k, 3) int64
    reference_index : int or None
        Index into ``frames`` of the reference pose; None for the template.
    contacts : dict
        ``limb_contacts_template`` and ``limb_contacts_reference`` (empty without auto).
    """
    settings.check("cage", {"from_motion": motion, "reference": reference})
    template = np.asarray(template, dtype=np.float64)
    frames = np.asarray(frames, dtype=np.float64)
    index, model, contacts = None, template, {}
    if reference == "auto":
        counts = limb_contacts(np.concatenate([template[None], frames]))
        best = int(np.argmin(counts))
        contacts = {"limb_contacts_template": int(counts[0]),
                    "limb_contacts_reference": int(counts[best])}
        if best > 0:
            index, model = best - 1, frames[best - 1]
    cage_v, cage_f = build_cage(model, faces, target_vertices=target_vertices,
                                clearance=clearance, frames=frames if motion else None,
                                path=path)
    return cage_v, cage_f, index, contacts



def _separations(vertices, faces, frames, clearance, diag):
    """How the cage passes between parts: given the ``frames`` (t, m, 3), those that part
    (:class:`~cagetrack.cage.gaps.PartingGaps`); without (None), those far apart along the
    surface (:class:`~cagetrack.cage.gaps.ContactGaps`). ``clearance`` and ``diag`` (the
    bounding-box diagonal) in model units."""
    if frames is not None:
        return PartingGaps(vertices, faces, frames, clearance)
    # Gaps are opened to the first ball's diameter plus the offsets, so it passes through.
    return ContactGaps(vertices, faces, clearance,
                       2 * (_ATTEMPTS[0][0] * diag + OFFSET * clearance))


def _model_topology(vertices, faces):
    """The model's :func:`~cagetrack.cage.topology.surface_topology`, with a warning when
    its genus is not defined."""
    wanted = surface_topology(vertices, faces)
    if wanted["genus"] is None:
        log.warning("the model has edges of more than two faces: its genus is not defined, "
                    "and the cage's is not checked")
    return wanted


def _topology_text(topology):
    """``genus 2`` or ``2 components of genus 0 in all``, from :func:`surface_topology`."""
    if topology["components"] == 1:
        return f"genus {topology['genus']}"
    return f"{topology['components']} components of genus {topology['genus']} in all"


def _bridged(vertices, cage_v, cage_f, pairs, gaps):
    """The ``pairs`` (p, 2) of model vertices, with their ``gaps`` (p,), that the cage
    bridges (:func:`~cagetrack.cage.check.bridged_pairs`): where it joins parts."""
    bridged = bridged_pairs(cage_v, cage_f, vertices[pairs[:, 0]], vertices[pairs[:, 1]])
    return pairs[bridged], gaps[bridged]


def _joined(vertices, wanted, got, joins):
    """One line saying how the cage's topology differs from the model's, and where.

    Where: at most ``_SPOTS`` of the pairs the cage bridges (``joins``, of
    :func:`_bridged`), the narrowest first, ``_SPOT_SPACING`` of the diagonal apart.
    """
    counts = [(got["genus"] - wanted["genus"], "handle"),
              (got["components"] - wanted["components"], "component")]
    how = ", ".join(f"{abs(n)} {noun}{'s' * (abs(n) != 1)} too {'many' if n > 0 else 'few'}"
                    for n, noun in counts if n)
    text = (f"the generated cage has {_topology_text(got)} where the template has "
            f"{_topology_text(wanted)} ({how})")
    pairs, gaps = joins
    diag = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    digits = max(0, int(np.ceil(-np.log10(1e-3 * diag))))     # a thousandth of the size
    spots = []
    for k in np.argsort(gaps, kind="stable"):
        middle = vertices[pairs[k]].mean(axis=0)
        if len(spots) < _SPOTS and all(np.linalg.norm(middle - m) > _SPOT_SPACING * diag
                                       for m, _, _ in spots):
            spots.append((middle, pairs[k], gaps[k]))
    if not spots:
        joined = got["genus"] > wanted["genus"] or got["components"] < wanted["components"]
        return f"{text}: it {'joins parts' if joined else 'fills a hole'} of the template"
    where = "; ".join(f"vertices {a} and {b}, {gap:.3g} apart at "
                      f"({', '.join(f'{x + 0.0:.{digits}f}' for x in middle.round(digits))})"
                      for middle, (a, b), gap in spots)
    return (f"{text}: it joins parts that come close but are far apart along the surface, "
            f"too close for two cage sheets between them, near {where}; give the capture "
            f"a cage, or a template with those parts further apart")


def _refined(cage_v, cage_f, vertices, frames, local, clearance):
    """The fitted cage with its vertices moved so its coordinates span the frames better.

    :func:`~cagetrack.cage.refine.refine_positions` on about ``_REFINE_POINTS`` evenly
    spread template vertices, each cage vertex within ``_REFINE_REACH`` of its shortest
    edge per axis; where the move makes the worst triangle or crease worse
    (:func:`~cagetrack.cage.refine.shape_guarded`) or faces cross
    (:func:`~cagetrack.cage.clearance._guarded`) it is halved for their vertices, then
    the clearance is fitted again.

    Returns the (n, 3) positions; the fitted cage's if that fit or
    :func:`~cagetrack.cage.check.check_cage` fails.
    """
    points = np.arange(0, vertices.shape[0], max(1, vertices.shape[0] // _REFINE_POINTS))
    motion = frames[motion_frames(frames.shape[0])][:, points]
    reach = _REFINE_REACH * _shortest_edges(cage_v, cage_f)
    moved = refine_positions(cage_v, cage_f, vertices[points], motion, reach,
                             iterations=_REFINE_ITERATIONS)
    # Slivers and sharp creases can make the tet boundary invert when snapped onto the
    # cage: no triangle or crease may end up worse than the decimated cage's worst.
    step, _ = _guarded(cage_v, cage_f, shape_guarded(cage_v, cage_f, moved - cage_v))
    try:
        refined = _fit_clearance(cage_v + step, cage_f, vertices, local, clearance)
        check_cage(refined, cage_f, model_vertices=vertices)
    except InputError as exc:
        log.info("refined cage is not valid (%s); keeping the fitted one", exc.problem)
        return cage_v
    except RuntimeError as exc:
        log.info("refined cage could not be refitted (%s); keeping the fitted one", exc)
        return cage_v
    return refined


