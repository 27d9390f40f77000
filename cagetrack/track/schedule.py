"""A frame's coarse-to-fine schedule, sized by how far the recent predictions missed."""

from __future__ import annotations

from cagetrack.track.options import Level

# The coarsest gate, fraction of the diagonal: half the figure's size matches across
# the whole of it.
WIDEST_GATE = 0.5


def schedule(levels: tuple[Level, ...], *, motion_gate: float,
             misses: list[float] | None) -> tuple[Level, ...]:
    """The levels of the next frame: ``levels`` after the coarser ones the motion asks for.

    Parameters
    ----------
    levels : tuple of Level
        The fine schedule, first gate first.
    motion_gate : float, keyword-only
        Coarser levels (gates doubling from the first's, with its prior weight and
        iterations, up to :data:`WIDEST_GATE`) go first until the first gate is at
        least this many times the largest recent miss; 0: ``levels`` alone.
    misses : list of float or None, keyword-only
        The recent frames' prediction misses (the samples' largest distance from the
        prediction to the result, fraction of the diagonal); None or empty while the
        prediction has no velocity yet: the first gate is then doubled once.

    Returns
    -------
    tuple of Level
    """
    if not motion_gate:
        return levels
    first = levels[0]
    need = motion_gate * max(misses) if misses else 2 * first.gate
    coarse, gate = [], first.gate
    while gate < need and 2 * gate <= WIDEST_GATE:
        gate *= 2
        coarse.insert(0, Level(gate, first.prior_weight, first.iterations))
    return tuple(coarse) + levels
