"""Build a coarse cage around a closed model mesh.

Savoye & Franco ask for a cage "topologically similar to the enclosed object": where the
body has a gap (between the legs, between an arm and the torso) the cage must have one
too, or the two sides share cage vertices and move together. Recipe:

1. Wrap the model in an offset surface with CGAL's alpha wrap (through MeshLab; closed,
   2-manifold and free of self-intersections by construction). The carving ball is small
   (radius 1 % of the bounding-box diagonal) and the offset half the clearance, so the
   wrap fills creases and contacts but follows the body into every gap wider than about
   the ball's diameter.
2. Simplify the wrap to the target vertex count with topology-preserving quadric edge
   collapse. Given the capture's frames, each vertex's quadric is weighted by how far its
   neighbourhood is from moving rigidly over the sequence: joints, and places where two
   limbs that move apart pass close by, keep more cage vertices; rigid segments fewer.
   A few weighting strengths are tried and the cage whose coordinates best span the
   frames is kept.
3. Fit: move the cage vertices, by a sequence of small linear programmes, the least (in
   L1) that puts every model vertex inside with its clearance, with linearized
   constraints that keep nearby, non-adjacent parts of the cage (vertex-face and
   edge-edge pairs) apart; a step that still makes the cage cross itself is halved for
   the vertices involved.
4. Given the frames, move the fitted cage's vertices (each within 0.3 of its shortest
   edge per axis, and no sliver or crease worse than the decimated cage's worst) to lower
   the subspace residual of the frames, with mean value coordinates of template points
   as the proxy (:mod:`cagetrack.cage.refine`), then fit the clearance again. Quadrics
   place the vertices for the surface, not for the motion: on crane (141 vertices) this
   lowered the harmonic subspace optimum from 0.273 % to 0.218 % of the diagonal and the
   workflow's fit from 0.287 % to 0.227 % (docs/benchmarks.md, issue 14).

Given the frames, the cage is made to pass between two parts of the body that are close
in the reference pose and move apart in the sequence (the legs below the crotch, an arm
at the torso: :func:`~cagetrack.cage.motion.parting_pairs`):

- there a model vertex keeps only a third of the gap as clearance (at least a quarter of
  the default), so two cage sheets and the space between them fit;
- the wrap's offset is half the least clearance (with the default offset the wrap fills
  the gap again and nothing changes on crane);
- the wrap is made around the model with every such gap narrower than the smallest
  ball's diameter plus the offsets opened to that width (each side moved back by half
  the shortfall), so the ball passes between the two sides; the fit then clears the real
  model.

With one clearance everywhere the fit had to push the cage's crotch down until both legs
cleared by the full distance, and the thighs just below the body's crotch shared cage
vertices: on crane the cage joined the legs 5 cm below the body (0.405 of the height
against 0.435), the largest error of the fit (6.3 cm, raised leg, frame 96); at 240
vertices that fit failed and the larger ball bridged the legs to mid-thigh (13 cm).

If the simplified wrap crosses itself or the fit cannot clear the model, the wrap is
redone with a larger ball, which bridges the narrowest gaps. The result is validated with
:func:`cagetrack.cage.check.check_cage` before it is returned.
"""

from __future__ import annotations

import logging

import numpy as np
import pymeshlab

from cagetrack import settings
from cagetrack.cage.check import check_cage
from cagetrack.cage.clearance import (_VERTEX_TOLERANCE, _fit_clearance, _guarded,
                                      _shortest_edges)
from cagetrack.cage.motion import (checked_sequence, limb_contacts, motion_frames,
                                   motion_nonrigidity, parting_gaps, parting_pairs)
from cagetrack.cage.refine import refine_positions, shape_guarded
from cagetrack.coords.mean_value import mean_value_coordinates
from cagetrack.coords.subspace import subspace_projection
from cagetrack.errors import InputError
from cagetrack.geom.distance import self_intersecting_faces
from cagetrack.geom.kdtree import KDTree

log = logging.getLogger(__name__)


# Alpha-wrap ball sizes tried in turn, fractions of the bounding-box diagonal. The smallest
# keeps limbs apart (crane's legs are 5 cm, 2.3 %, apart just below the crotch); the larger
# ones bridge narrow gaps that a cage of the requested size cannot pass through.
_ALPHAS = (0.01, 0.02, 0.03)
# Wrap offset, fraction of the clearance: a tight wrap keeps gaps open; the fit adds the
# rest where the coarse cage cuts inside.
_OFFSET = 0.5
# The workflow's cage settings: the defaults and bounds of target_vertices (vertices),
# clearance (a fraction of the diagonal there), motion (from_motion) and reference.
_SETTINGS = settings.block_defaults("cage")
# Where the body parts (parting_gaps), the cage must pass between the two sides: a model
# vertex there keeps _PARTING_SHARE of its gap as clearance (two cage sheets and the space
# between them fit), the full clearance at most and _PARTING_FLOOR of it at least. Gaps
# narrower than 3 floors stay bridged: the body itself almost touches there.
_PARTING_SHARE = 1.0 / 3.0
_PARTING_FLOOR = 0.25
# Quadric weights (residual / median) ** exponent, one candidate cage per exponent: the
# simplification reacts to small weight changes unpredictably, and which strength is best
# differs from capture to capture, so the candidate whose span(H) (mean value
# coordinates of about _SCORE_POINTS template vertices) best fits those frames is kept.
_EXPONENTS = (0.25, 0.5, 0.75, 1.0)
_SCORE_POINTS = 2000
# Then the fitted cage's vertices are moved to lower that residual (on _REFINE_POINTS
# template vertices; L-BFGS iterations; each vertex at most _REFINE_REACH of its shortest
# edge per axis, the clearance fit's trust region, so fans do not fold): decimation places
# them by surface quadrics, which know nothing of the motion.
_REFINE_POINTS = 1000
_REFINE_ITERATIONS = 8
_REFINE_REACH = 0.3
def build_cage(vertices: np.ndarray, faces: np.ndarray, *,
               target_vertices: int = _SETTINGS["vertices"],
               clearance: float | None = None,
               frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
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
        Smallest allowed distance from a model vertex to the cage surface, model units.
        Default: the setting ``cage.clearance`` times the model's bounding-box diagonal.
    frames : (t, m, 3) float array, keyword-only
        The sequence the cage will animate, in correspondence with ``vertices`` (model
        units; at most 35 evenly spaced frames are used). When given, the cage spends its
        vertices where the motion is least rigid.

    Returns
    -------
    cage_vertices : (n, 3) float64 array
        Cage positions, model units.
    cage_faces : (k, 3) int64 array
        Zero-based triangles, counter-clockwise seen from outside.

    Raises
    ------
    ValueError
        On wrongly shaped arrays, out-of-range indices, non-finite positions, a too small
        ``target_vertices`` or a non-positive ``clearance``.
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
    local = clearance if frames is None else local_clearance(vertices, frames, clearance)

    # Offset half the least clearance, or the wrap fills the parting gaps; they are opened
    # for the smallest ball only: the larger ones are there to bridge narrow gaps.
    offset = _OFFSET * float(np.min(local))
    model = vertices if frames is None else _opened(vertices, frames,
                                                    2 * (_ALPHAS[0] * diag + offset))
    failures = []
    for alpha in _ALPHAS:
        wrap_v, wrap_f = _wrap(model, faces, alpha * diag, offset)
        if frames is None:
            cage_v, cage_f = _decimate(wrap_v, wrap_f, target_vertices, None)
        else:
            cage_v, cage_f = _best_weighted_decimation(
                wrap_v, wrap_f, target_vertices, residual[KDTree(vertices).query(wrap_v)[1]],
                vertices, frames)
        try:
            cage_v = _fit_clearance(cage_v, cage_f, vertices, local, clearance)
            report = check_cage(cage_v, cage_f, model_vertices=vertices)
        except InputError as exc:
            failures.append(f"alpha {alpha:g}: {exc.problem}")
        except RuntimeError as exc:
            failures.append(f"alpha {alpha:g}: {exc}")
        else:
            if abs(report["vertices"] - target_vertices) <= _VERTEX_TOLERANCE * target_vertices:
                # Refined only once valid: a wrap ball that fails costs no refinement.
                return (cage_v if frames is None else
                        _refined(cage_v, cage_f, vertices, frames, local, clearance)), cage_f
            failures.append(f"alpha {alpha:g}: {report['vertices']} vertices")
        if alpha != _ALPHAS[-1]:
            log.info("cage with wrap ball %g of the diagonal failed (%s); trying a larger "
                     "ball", alpha, failures[-1].partition(": ")[2])
    raise RuntimeError(f"could not build a valid {target_vertices}-vertex cage with clearance "
                       f"{clearance:.4g} ({'; '.join(failures)})")


def build_sequence_cage(template: np.ndarray, faces: np.ndarray, frames: np.ndarray, *,
                        target_vertices: int = _SETTINGS["vertices"],
                        clearance: float | None = None,
                        motion: bool = _SETTINGS["from_motion"],
                        reference: str = _SETTINGS["reference"]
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
    target_vertices, clearance : keyword-only
        As :func:`build_cage`.
    motion : bool, keyword-only
        Weigh the simplification by the frames' non-rigidity (:func:`build_cage`'s
        ``frames``; the setting ``cage.from_motion``).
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
                                clearance=clearance, frames=frames if motion else None)
    return cage_v, cage_f, index, contacts


def local_clearance(vertices: np.ndarray, frames: np.ndarray, clearance: float) -> np.ndarray:
    """The clearance each model vertex gets: less where the body parts nearby.

    Parameters
    ----------
    vertices : (m, 3) float64 array
        Reference pose, model units.
    frames : (t, m, 3) float64 array
        The sequence, in correspondence.
    clearance : float
        The clearance elsewhere, model units.

    Returns
    -------
    (m,) float64 array, model units
        A third of the gap to the nearest vertex the vertex parts from
        (:func:`~cagetrack.cage.motion.parting_gaps`), between a quarter of
        ``clearance`` and ``clearance``.
    """
    gaps = parting_gaps(vertices, frames, clearance / _PARTING_SHARE)
    return np.clip(_PARTING_SHARE * gaps, _PARTING_FLOOR * clearance, clearance)


def _opened(vertices, frames, width):
    """The model with every parting gap narrower than ``width`` widened to it, (m, 3).

    Each end of a parting pair (:func:`~cagetrack.cage.motion.parting_pairs`) moves away
    from the other by half the shortfall (the mean over its pairs), so the wrap ball
    passes between the two sides; the fit then clears the real model.
    """
    pairs, gaps = parting_pairs(vertices, frames, width)
    pairs, gaps = pairs[gaps > 0], gaps[gaps > 0]      # coincident ends: no direction
    unit = (vertices[pairs[:, 0]] - vertices[pairs[:, 1]]) / gaps[:, None]
    push = 0.5 * (width - gaps)[:, None] * unit                                  # (p, 3)
    total = np.zeros_like(vertices)
    count = np.zeros(vertices.shape[0])
    np.add.at(total, pairs[:, 0], push)
    np.add.at(total, pairs[:, 1], -push)
    np.add.at(count, pairs.ravel(), 1.0)
    return vertices + total / np.maximum(count, 1.0)[:, None]


def _subspace_rms(cage_v, cage_f, points, motion):
    """RMS distance of the frames from their least-squares fit in span(H), model units.

    ``H`` is the (s, n) mean value coordinates of the template ``points`` (s, 3) in the
    cage; ``motion`` (t, s, 3) the same points in the frames. Points need not be inside.
    """
    fitted = subspace_projection(mean_value_coordinates(points, cage_v, cage_f), motion)
    return float(np.sqrt(np.mean(np.sum((motion - fitted) ** 2, axis=2))))


def _best_weighted_decimation(wrap_v, wrap_f, target, residual, vertices, frames):
    """The motion-weighted simplification of the wrap that represents the frames best.

    ``residual`` (w,) is the non-rigidity at each wrap vertex (positive); one candidate
    per exponent in ``_EXPONENTS``, scored by :func:`_subspace_rms` on evenly spread
    template vertices and frames. Candidates that cross themselves (on crane, one of the
    four) cannot be fitted and are passed over, unless all do; then the caller's fit
    fails and tries a larger wrap ball. Returns (n, 3) float64 positions, (k, 3) int64
    faces.
    """
    points = np.arange(0, vertices.shape[0], max(1, vertices.shape[0] // _SCORE_POINTS))
    motion = frames[motion_frames(frames.shape[0])][:, points]
    ratio = residual / np.median(residual)
    candidates = [_decimate(wrap_v, wrap_f, target, ratio ** exponent)
                  for exponent in _EXPONENTS]
    usable = [c for c in candidates if not self_intersecting_faces(*c).any()] or candidates
    scores = [_subspace_rms(cage_v, cage_f, vertices[points], motion)
              for cage_v, cage_f in usable]
    return usable[int(np.argmin(scores))]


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
    # Slivers and sharp creases made the tet boundary invert when snapped onto the cage
    # (in one of 13 benchmark runs at 141 on crane, all three attempts): no triangle or
    # crease may end up worse than the decimated cage's worst.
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


def _wrap(vertices, faces, alpha, offset):
    """Alpha wrap of the model: (w, 3) float64 positions and (k, 3) int64 triangles."""
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertices, faces))
    ms.generate_alpha_wrap(alpha=pymeshlab.PureValue(alpha), offset=pymeshlab.PureValue(offset))
    mesh = ms.current_mesh()
    return (np.asarray(mesh.vertex_matrix(), dtype=np.float64),
            np.asarray(mesh.face_matrix(), dtype=np.int64))


def _decimate(vertices, faces, target, quality):
    """Quadric edge collapse of a closed mesh to about ``target`` vertices, same topology.

    ``quality`` ((w,) float array or None) scales each vertex's quadric error, so highly
    weighted vertices are collapsed last. Returns (n, 3) float64 positions and (k, 3)
    int64 outward-oriented triangles.
    """
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertices, faces, v_scalar_array=quality)
                if quality is not None else pymeshlab.Mesh(vertices, faces))
    # Every option is passed: MeshLab keeps a filter's last values, so an omitted one
    # (qualityweight in particular) would depend on whatever ran before in the process.
    # A closed triangle mesh has E = 3 F / 2, so its Euler characteristic V - F / 2 (which
    # a topology-preserving collapse keeps, whatever the genus and component count)
    # fixes the face count of a mesh of ``target`` vertices.
    euler = vertices.shape[0] - faces.shape[0] // 2
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=2 * (target - euler), targetperc=0.0, qualitythr=0.3,
        preserveboundary=False, boundaryweight=1.0, preservenormal=True,
        preservetopology=True, optimalplacement=True, planarquadric=True,
        planarweight=0.001, qualityweight=quality is not None, autoclean=True,
        selected=False)
    mesh = ms.current_mesh()
    return (np.asarray(mesh.vertex_matrix(), dtype=np.float64),
            np.asarray(mesh.face_matrix(), dtype=np.int64))

