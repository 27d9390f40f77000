"""The paper's least-squares cage fit (eq. 3), precomputed once for fixed constraints.

For fixed constraints S the minimizer of

    w ||L c - delta||^2 + ||H_S c - v_S||^2

is linear in the targets and in the differential coordinates:
``c = D @ delta + P @ v_S``. :meth:`CageFitter.solve` computes ``P`` (n × s) and ``D``
(n × n) once from a QR factorization of the stacked system ``[sqrt(w) L; H_S]`` (better
conditioned than the normal equations); fitting a frame is then one small matrix
product, ``offset + P @ v_S`` with ``offset = D @ delta``, for all frames of a chunk at
once.

Two refinements make the fit frame-dependent and iterate around the same factorization
(:class:`FitOptions`):

- rotation-aware differential coordinates: ``delta_k`` is rotated by the rotation of
  cage vertex k's one-ring in the current fit (:mod:`cagetrack.geom.rotations`), and the fit
  is redone with ``D @ delta'``, no new factorization;
- a robust loss (:mod:`cagetrack.fit.robust`): constraints with large residuals get IRLS
  weights ``omega < 1``; the normal matrix changes only in their rows, so each frame
  re-solves ``M0 - H_O^T diag(1 - omega_O) H_O`` (n × n), ``O`` the down-weighted ones.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import cached_property

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from cagetrack import settings
from cagetrack.errors import InputError
from cagetrack.fit import temporal
from cagetrack.fit.robust import huber_weights
from cagetrack.geom.rotations import OneRings
from cagetrack.io import h5store

FORMAT = "fit_solver"
FORMAT_VERSION = 1
# The workflow's fit settings: FitOptions' defaults and bounds.
_SETTINGS = settings.block_defaults("fit")


def effective_weight(weights_s: np.ndarray, laplacian: sp.spmatrix, weight: float) -> float:
    """Scale-free Laplacian weight: ``weight * ||H_S||_F^2 / ||L||_F^2``.

    Both terms of eq. 3 are squared lengths, but their sizes grow with the number of
    constraints and with the cage's tessellation; normalizing by the two operators'
    Frobenius norms makes one ``weight`` mean the same balance for any capture.
    """
    lap_norm2 = float(sp.csr_matrix(laplacian).power(2).sum())
    return weight * float(np.square(weights_s).sum()) / lap_norm2


@dataclass(frozen=True)
class FitOptions:
    """How each frame is fitted beyond the paper's linear solve.

    Each is the setting of that name in the workflow's ``fit`` block, with its default and
    bounds (out of bounds: :class:`~cagetrack.errors.InputError`, a ``ValueError``).

    Attributes
    ----------
    rotations : bool
        Rotate every cage vertex's rest differential coordinate by its one-ring's rotation
        in the current fit (default True: less volume loss, and a lower error at few
        constraints, for a few times the linear fit's cost).
    loss : {"l2", "huber"}
        ``"l2"``: the paper's least squares; ``"huber"``: IRLS with Huber weights on each
        constraint's residual length, so outlier targets have a bounded pull.
    huber_threshold : float
        Huber's threshold in units of the frame's robust residual scale, > 0.
    iterations : int
        Refinement passes after the linear fit when ``rotations`` or a robust loss is on,
        >= 1; each re-estimates rotations and weights from the current fit. One pass is
        enough for the rotations; Huber needs two to five.
    temporal_weight : float
        Weight of the temporal smoothing of :mod:`cagetrack.fit.temporal`, >= 0 (0: off).
    """

    rotations: bool = _SETTINGS["rotations"]
    loss: str = _SETTINGS["loss"]
    huber_threshold: float = _SETTINGS["huber_threshold"]
    iterations: int = _SETTINGS["iterations"]
    temporal_weight: float = _SETTINGS["temporal_weight"]

    def __post_init__(self):
        settings.check("fit", asdict(self))

    @property
    def refines(self) -> bool:
        """Whether frames are refined after the linear fit."""
        return self.rotations or self.loss != "l2"


@dataclass(frozen=True)
class CageFitter:
    """The fit of eq. 3 for fixed constraints S.

    Attributes
    ----------
    matrix : (n, s) float64
        P, from constraint positions to cage positions.
    delta_map : (n, n) float64
        D, from (rotated) differential coordinates to cage positions.
    delta : (n, 3) float64, scene units
        Rest differential coordinates ``L @ rest``.
    offset : (n, 3) float64, scene units
        ``D @ delta``: the cage for all-zero constraints (the Laplacian term's pull).
    weights_s : (s, n) float64
        H_S, the rows of H of the constrained vertices.
    normal_matrix : (n, n) float64
        ``w LᵀL + H_Sᵀ H_S``, re-weighted per frame by a robust loss.
    rest : (n, 3) float64, scene units
        The rest cage (for one-ring rotations).
    faces : (k, 3) int64
        The cage's triangles.
    weight_effective : float
        The Laplacian weight actually used (see :func:`effective_weight`).
    options : FitOptions
    """

    matrix: np.ndarray
    delta_map: np.ndarray
    delta: np.ndarray
    offset: np.ndarray
    weights_s: np.ndarray
    normal_matrix: np.ndarray
    rest: np.ndarray
    faces: np.ndarray
    weight_effective: float
    options: FitOptions = field(default_factory=FitOptions)

    @classmethod
    def solve(cls, rig, constraints: np.ndarray, *, weight: float,
              options: FitOptions = FitOptions()) -> "CageFitter":
        """Precompute the fit by QR of the stacked system ``[sqrt(w) L; H_S]``.

        Parameters
        ----------
        rig : cagetrack.rig.Rig
            Uses its ``weights`` (m × n), ``laplacian``, ``delta``, ``cage_vertices`` and
            ``cage_faces``.
        constraints : (s,) int array
            Indices of the constrained template vertices.
        weight : float, keyword-only
            Scale-free Laplacian weight, >= 0; 0 gives the plain least-squares projection
            onto span(H_S), which then must have full column rank.
        options : FitOptions, keyword-only

        Raises
        ------
        ValueError
            On a negative weight, out-of-range constraints, or constraints that do not
            determine the cage.
        """
        h = np.asarray(rig.weights)
        s_idx = np.asarray(constraints, dtype=np.int64)
        if s_idx.ndim != 1 or s_idx.size == 0 or s_idx.min() < 0 or s_idx.max() >= h.shape[0]:
            raise ValueError(f"constraints must be a non-empty (s,) array of indices in "
                             f"0..{h.shape[0] - 1}, got shape {s_idx.shape}")
        if not weight >= 0:
            raise ValueError(f"weight must be >= 0, got {weight}")
        hs = np.asarray(h[s_idx], dtype=np.float64)
        delta = np.asarray(rig.delta, dtype=np.float64)
        n = hs.shape[1]
        w = effective_weight(hs, rig.laplacian, weight) if weight else 0.0
        a = np.vstack([np.sqrt(w) * sp.csr_matrix(rig.laplacian).toarray(), hs])
        q, r = la.qr(a, mode="economic")
        diag = np.abs(np.diag(r))
        if diag.min() <= 1e-12 * diag.max():
            raise ValueError(f"the {s_idx.size} constraints do not determine the {n} cage "
                             "vertices; add constraints or a Laplacian weight")
        # c = R^-1 Qᵀ [sqrt(w) delta; v_S], split into its delta and v_S parts.
        delta_map = la.solve_triangular(r, np.sqrt(w) * q[:n].T)
        return cls(matrix=la.solve_triangular(r, q[n:].T), delta_map=delta_map, delta=delta,
                   offset=delta_map @ delta, weights_s=hs, normal_matrix=r.T @ r,
                   rest=np.asarray(rig.cage_vertices, dtype=np.float64),
                   faces=np.asarray(rig.cage_faces, dtype=np.int64), weight_effective=w,
                   options=options)

    @cached_property
    def _rings(self) -> OneRings:
        return OneRings(self.rest, self.faces)

    def leverages(self) -> np.ndarray:
        """Diagonal of the hat matrix ``H_S P``: each constraint's pull on its own fit, (s,)."""
        return np.einsum("sn,ns->s", self.weights_s, self.matrix)

    def fit(self, targets: np.ndarray) -> np.ndarray:
        """Cage positions for one frame or a stack of frames.

        Parameters
        ----------
        targets : (s, 3) or (F, s, 3) float array, scene units
            Positions of the constrained vertices.

        Returns
        -------
        (n, 3) or (F, n, 3) float64, C-contiguous, scene units.
        """
        v = np.asarray(targets, dtype=np.float64)
        if v.ndim not in (2, 3) or v.shape[-2:] != (self.matrix.shape[1], 3):
            raise ValueError(f"targets must be ({self.matrix.shape[1]}, 3) or "
                             f"(F, {self.matrix.shape[1]}, 3), got {v.shape}")
        single = v.ndim == 2
        v = v[None] if single else v
        (n, s), f = self.matrix.shape, v.shape[0]
        # Frames-last, (s, 3, F) and (n, 3, F): each product below is one matrix product for
        # the whole batch, and the one-ring rotations run on contiguous rows.
        v = np.ascontiguousarray(v.transpose(1, 2, 0))
        pulled = (self.matrix @ v.reshape(s, 3 * f)).reshape(n, 3, f)   # the same every pass
        linear = pulled + self.offset[:, :, None]
        cages = linear
        opts = self.options
        for _ in range(opts.iterations if opts.refines else 0):
            if opts.rotations:
                delta = self._rings.rotate_frames_last(self.delta, cages)
                linear = (self.delta_map @ delta.reshape(n, 3 * f)).reshape(n, 3, f) + pulled
            if opts.loss == "huber":
                fitted = (self.weights_s @ cages.reshape(n, 3 * f)).reshape(s, 3, f)
                lengths = np.linalg.norm(v - fitted, axis=1).T
                weights = huber_weights(lengths, threshold=opts.huber_threshold)
                cages = self._reweighted(linear, v, weights)
            else:
                cages = linear
        cages = np.ascontiguousarray(cages.transpose(2, 0, 1))
        return cages[0] if single else cages

    def _reweighted(self, linear: np.ndarray, v: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Weighted fits ``M_omega^-1 (M0 c_linear - H_Oᵀ (1 - omega_O) v_O)`` frame by frame.

        ``M0 c_linear`` is the right-hand side of the unweighted fit (with this pass's
        differential coordinates); only the down-weighted constraints O change the
        system, so each frame costs ``|O| n² + n³/3``, not ``s n²``. ``linear`` (n, 3, F)
        and ``v`` (s, 3, F) are frames-last, ``weights`` is (F, s); returns (n, 3, F).
        """
        n, _, f = linear.shape
        rhs = (self.normal_matrix @ linear.reshape(n, 3 * f)).reshape(n, 3, f)
        out = linear.copy()
        for i in range(f):
            down = np.flatnonzero(weights[i] < 1.0)
            if down.size == 0:
                continue
            shrink = (1.0 - weights[i, down])[:, None]
            h_o = self.weights_s[down]
            system = self.normal_matrix - h_o.T @ (shrink * h_o)
            out[:, :, i] = la.cho_solve(la.cho_factor(system),
                                        rhs[:, :, i] - h_o.T @ (shrink * v[down, :, i]))
        return out


def fit_frames(fitter: CageFitter, read_targets: Callable[[int], np.ndarray],
               sequence: Sequence[int], frames: Sequence[int]) -> np.ndarray:
    """Fit some frames of a sequence; with temporal smoothing, through their halo.

    Parameters
    ----------
    fitter : CageFitter
    read_targets : callable
        ``read_targets(frame)`` -> (s, 3) positions of the constrained vertices.
    sequence : sequence of int
        Every frame number of the capture, increasing.
    frames : sequence of int
        The frames wanted, each in ``sequence``.

    Returns
    -------
    (len(frames), n, 3) float64, scene units, in the order of ``frames``.
    """
    seq = np.asarray(sequence, dtype=np.int64)
    wanted = np.asarray(frames, dtype=np.int64)
    if seq.ndim != 1 or seq.size == 0 or (np.diff(seq) <= 0).any():
        raise ValueError("sequence must be a non-empty increasing list of frame numbers")
    pos = np.searchsorted(seq, wanted).clip(0, seq.size - 1)
    missing = wanted[seq[pos] != wanted]
    if missing.size:
        raise ValueError(f"frame {missing[0]} is not in the sequence")
    weight = fitter.options.temporal_weight
    span = temporal.window(pos, seq.size, weight=weight)
    cages = fitter.fit(np.stack([read_targets(int(seq[i])) for i in span]))
    cages = temporal.smooth_in_time(cages, span, weight=weight)
    return cages[np.searchsorted(span, pos)]


def write_solver(path: str | os.PathLike, fitter: CageFitter, constraints: np.ndarray,
                 parameters: dict) -> None:
    """Write the precomputed fit (layout: ``schemas/fit_solver.yaml``), atomically.

    ``parameters`` (JSON-serializable) is stored with ``weight_effective`` and the fit
    options added.
    """
    with h5store.create(path, FORMAT, FORMAT_VERSION) as f:
        f["constraints"] = np.asarray(constraints, dtype=np.int64)
        f["matrix"] = fitter.matrix
        f["offset"] = fitter.offset
        f["delta_map"] = fitter.delta_map
        f["delta"] = fitter.delta
        f["weights_s"] = fitter.weights_s
        f["normal_matrix"] = fitter.normal_matrix
        f["cage/vertices"] = fitter.rest
        f["cage/faces"] = fitter.faces
        h5store.put_json(f, "parameters", {**parameters, "options": asdict(fitter.options),
                                           "weight_effective": fitter.weight_effective})


def read_solver(path: str | os.PathLike) -> tuple[CageFitter, np.ndarray, dict]:
    """Read a solver file: ``(fitter, constraints (s,) int64, parameters)``."""
    with h5store.open_checked(path, FORMAT) as f:
        params = h5store.get_json(f, "parameters")
        try:
            options = FitOptions(**params["options"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(path, f"bad fit options in 'parameters' ({exc})") from None
        fitter = CageFitter(matrix=f["matrix"][:], delta_map=f["delta_map"][:],
                            delta=f["delta"][:], offset=f["offset"][:],
                            weights_s=f["weights_s"][:], normal_matrix=f["normal_matrix"][:],
                            rest=f["cage/vertices"][:], faces=f["cage/faces"][:],
                            weight_effective=params["weight_effective"],
                            options=options)
        return fitter, f["constraints"][:], params
