"""Move the rest cage's vertices so its coordinates span the sequence better.

The cage's quality is how close the frames come to span(H) (the subspace optimum,
:func:`~cagetrack.coords.subspace.subspace_projection`). Decimation places the cage
vertices by surface quadrics, which know nothing of the motion. Here the rest positions
are moved, by L-BFGS within a box, to lower the subspace residual of mean value
coordinates (closed form, cheap) of about a thousand template points, the proxy the
builder already ranks its candidates by.

Gradient: with C = H^+ X the least-squares cages and R = X - H C the residual, the
derivative of ||R||^2 with respect to H is -2 R C^T (variable projection, Golub and
Pereyra 1973: R is orthogonal to span(H)). Through the normalization h_i = w_i / sum(w)
it becomes a functional of the unnormalized per-face weights w, which is pulled back to
the face corners in reverse mode (about five times one evaluation of the weights; forward
differences, nine perturbed evaluations of every face, cost twice as much).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from cagetrack.coords.mean_value import NXT, PRV, cross3, face_terms


def _pullback(t, g):
    """The pullback of one evaluation of the mean value weights to the triangle corners.

    Parameters
    ----------
    t : FaceTerms
        :func:`cagetrack.coords.mean_value.face_terms` of q points for k triangles.
    g : (q, k, 3) float64 array
        Weights of a linear functional sum(g * t.w).

    Returns
    -------
    (k, 3, 3) float64: d sum(g * w) / d tri (face, corner, axis), summed over the points
    (reverse mode, line by line back through the forward formulas).
    """
    nxt, prv = NXT, PRV
    theta, c, st, sgn = t.theta, t.c, t.sin_t, t.sign
    sh, shm, chm = t.sin_half, t.sin_rest, np.cos(t.half - theta)
    den = t.sin_pair
    with np.errstate(divide="ignore", invalid="ignore"):
        gnm = g / t.denominator
        np.copyto(gnm, 0.0, where=t.skip)
        gdn = -gnm * t.w
        glen = gdn * st[:, :, nxt] * t.s[:, :, prv]
        # A term f(y[:, :, nxt]) sends its gradient to y's entries [:, :, prv], and back.
        gst = (gdn * t.length * t.s[:, :, prv])[:, :, prv]
        gs = (gdn * t.length * st[:, :, nxt])[:, :, nxt]
        gth = gnm + (-gnm * c[:, :, nxt])[:, :, nxt] + (-gnm * c[:, :, prv])[:, :, prv]
        gc = (-gnm * theta[:, :, prv])[:, :, prv] + (-gnm * theta[:, :, nxt])[:, :, nxt]
        gsc = gs * sgn * (-c / t.root)
        np.copyto(gsc, 0.0, where=t.skip)
        gc = gc + gsc
        gnum = gc / den
        gden = -gc * (c + 1.0) / den
        gst = gst + (gden * st[:, :, prv])[:, :, prv] + (gden * st[:, :, nxt])[:, :, nxt]
        gp = gnum * 2.0 * (np.cos(t.half) * shm + sh * chm)
        gh = gp[:, :, :1] + gp[:, :, 1:2] + gp[:, :, 2:]         # sum(axis=2), in order
        gth = gth - gnum * 2.0 * sh * chm + gst * np.cos(theta) + gh / 2.0
        rr = t.sin_edge ** 2 + t.cos_edge ** 2
        gsn = gth * t.cos_edge / rr
        gcs = -gth * t.sin_edge / rr
        gcr = [gsn * ci / t.sin_edge for ci in t.cross]
        for gci in gcr:
            np.copyto(gci, 0.0, where=t.skip)
    a, b, u = t.a, t.b, t.u
    bx, xa = cross3(b, gcr), cross3(gcr, a)
    ga = [gcs * b[i] + bx[i] for i in range(3)]
    gb = [gcs * a[i] + xa[i] for i in range(3)]
    gu = [ga[i][:, :, prv] + gb[i][:, :, nxt] for i in range(3)]
    ugu = u[0] * gu[0] + u[1] * gu[1] + u[2] * gu[2]
    gd = [(gu[i] - u[i] * ugu) / t.length + glen * u[i] for i in range(3)]
    return np.stack([gdi.sum(axis=0) for gdi in gd], axis=-1)


def _objective(flat, cage_f, points, stacked, *, chunk=100):
    """Subspace residual of mean value coordinates, and its gradient.

    Parameters
    ----------
    flat : (3n,) float64 array
        Cage vertex positions, model units, flattened from (n, 3).
    cage_f : (k, 3) int64 array
        Cage triangles.
    points : (s, 3) float64 array
        Template points, model units.
    stacked : (s, 3t) float64 array
        The points in t frames, frame-major along the columns.
    chunk : int, keyword-only
        Points per batch; the gradient adds up the batches' sums in order. Every batch's
        face terms are kept from the value for the gradient: memory about
        ``s * k * 600`` bytes.

    Returns
    -------
    value : float
        Mean over points and frames of the squared distance to the least-squares fit in
        span(H), model units squared.
    grad : (3n,) float64
        d value / d flat.
    """
    v = flat.reshape(-1, 3)
    n, k = v.shape[0], cage_f.shape[0]
    q = points.shape[0]
    tri = v[cage_f]
    terms = [face_terms(points[s:s + chunk], tri) for s in range(0, q, chunk)]
    w = np.zeros((q, n))
    np.add.at(w.T, cage_f.ravel(), np.concatenate([t.w for t in terms]).reshape(q, -1).T)
    total = w.sum(axis=1)
    hm = w / total[:, None]
    qm, rm = np.linalg.qr(hm)
    coef = qm.T @ stacked
    resid = stacked - qm @ coef
    scale = 3.0 / stacked.size
    value = float(np.sum(resid ** 2)) * scale
    grad_h = -2.0 * resid @ np.linalg.solve(rm, coef).T                  # (q, n)
    # h_i = w_i / W: d(sum_i G_i h_i) / dw_i = (G_i - G . h) / W.
    gt = (grad_h - np.sum(grad_h * hm, axis=1, keepdims=True)) / total[:, None]
    pulled = np.zeros((k, 3, 3))
    for s, t in zip(range(0, q, chunk), terms):
        pulled += _pullback(t, gt[s:s + chunk][:, cage_f])
    grad = np.zeros((n, 3))
    np.add.at(grad, cage_f.ravel(), pulled.reshape(-1, 3))
    return value, grad.ravel() * scale


def refine_positions(cage_v: np.ndarray, cage_f: np.ndarray, points: np.ndarray,
                     motion: np.ndarray, reach: np.ndarray, *,
                     iterations: int = 8) -> np.ndarray:
    """Rest cage positions with a lower mean-value subspace residual of the frames.

    Parameters
    ----------
    cage_v : (n, 3) float64 array
        Rest cage, model units; closed and outward (the points inside).
    cage_f : (k, 3) int64 array
        Its triangles.
    points : (s, 3) float64 array
        Template points, model units.
    motion : (t, s, 3) float64 array
        The same points in the frames, model units.
    reach : (n,) float64 array
        How far each vertex may move along each axis, model units.
    iterations : int, keyword-only
        L-BFGS iterations.

    Returns
    -------
    (n, 3) float64 positions, each within ``reach`` of its start (per axis). Clearance
    and self-intersection are not checked: the caller refits.
    """
    stacked = motion.transpose(1, 0, 2).reshape(points.shape[0], -1)
    # Scale-free problem: unknowns z = (V - V0) / reach within [-1, 1], the residual
    # relative to the start's (L-BFGS's tolerances are absolute).
    scale = np.repeat(np.asarray(reach, dtype=np.float64), 3)
    start = cage_v.ravel()
    # L-BFGS starts at z = 0, where the start's value (the reference) and gradient are.
    at_start = _objective(start, cage_f, points, stacked)
    first = at_start[0]

    def scaled(z):
        value, grad = at_start if not z.any() else _objective(start + scale * z, cage_f,
                                                              points, stacked)
        return value / first, grad * scale / first

    result = minimize(scaled, np.zeros_like(start), jac=True, method="L-BFGS-B",
                      bounds=[(-1.0, 1.0)] * start.size, options={"maxiter": iterations})
    return (start + scale * result.x).reshape(-1, 3)


def face_angles(cage_v: np.ndarray, cage_f: np.ndarray) -> np.ndarray:
    """Smallest corner angle of each triangle, (k,) float64 radians."""
    tri = cage_v[cage_f]
    angles = []
    for i in range(3):
        p, q = tri[:, NXT[i]] - tri[:, i], tri[:, PRV[i]] - tri[:, i]
        angles.append(np.arctan2(np.linalg.norm(np.cross(p, q), axis=1),
                                 np.sum(p * q, axis=1)))
    return np.min(angles, axis=0)


def edge_folds(cage_v: np.ndarray, cage_f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angle between the normals of the two faces at each edge of a closed mesh.

    Returns (e,) float64 radians (0 flat, pi folded flat onto itself) and the (e, 2)
    int64 faces at each edge.
    """
    tri = cage_v[cage_f]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    edges = np.sort(np.stack([cage_f, np.roll(cage_f, -1, axis=1)], axis=2).reshape(-1, 2),
                    axis=1)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    pairs = (order // 3).reshape(-1, 2)           # a closed mesh: two half-edges an edge
    cos = np.sum(normals[pairs[:, 0]] * normals[pairs[:, 1]], axis=1)
    return np.arccos(np.clip(cos, -1.0, 1.0)), pairs


def shape_guarded(cage_v: np.ndarray, cage_f: np.ndarray, step: np.ndarray, *,
                  halvings: int = 6) -> np.ndarray:
    """The step, halved where it makes the cage's worst triangle or crease worse.

    Parameters
    ----------
    cage_v : (n, 3) float64 array
        Cage before the step, model units.
    cage_f : (k, 3) int64 array
        Closed triangles.
    step : (n, 3) float64 array
        Proposed move, model units.
    halvings : int, keyword-only
        Halvings before the step is dropped at the vertices still involved.

    Returns
    -------
    (n, 3) float64: the step, halved (``halvings`` times, then zero) at the vertices of
    triangles whose smallest angle falls below the cage's smallest before the step, and
    of face pairs whose normals turn further apart than the cage's sharpest crease
    before it. Slivers and sharp creases are where snapping the tet mesh onto the cage
    inverts tets; the cage as decimated is the reference, so no threshold is set here.
    """
    floor = float(face_angles(cage_v, cage_f).min())
    ceiling = float(edge_folds(cage_v, cage_f)[0].max())
    step = step.copy()
    for attempt in range(halvings + 1):
        moved = cage_v + step
        folds, pairs = edge_folds(moved, cage_f)
        bad = np.zeros(cage_f.shape[0], dtype=bool)
        bad[face_angles(moved, cage_f) < floor] = True
        bad[pairs[folds > ceiling].ravel()] = True
        if not bad.any():
            break
        step[np.unique(cage_f[bad])] *= 0.5 if attempt < halvings else 0.0
    return step
