"""Cases the benchmarks share: the crane sequence, a synthetic capsule figure, and the
cage quality figure (the subspace optimum)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

CRANE = Path(__file__).resolve().parents[3] / "shared" / "data" / "crane" / "meshes"


def crane_sequence(cache: Path) -> tuple[np.ndarray, np.ndarray]:
    """All crane frames (175, 10002, 3) float64, cached as .npy, and the faces."""
    from cagetrack.io.meshio import read_mesh

    paths = sorted(CRANE.glob("mesh_*.obj"))
    _, faces = read_mesh(paths[0])
    if not cache.exists():
        np.save(cache, np.stack([read_mesh(p)[0] for p in paths]))
    return np.load(cache), faces


def synthetic_figure(frames: int = 24) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A capsule figure (legs 6 cm apart, arms 4 cm off the torso) and a swinging motion.

    Returns the template (m, 3), faces (f, 3) and frames (frames, m, 3), metres, y up.
    Arms and legs swing about the shoulders and hips in opposite phase; each limb's
    rotation is blended in over 15 cm at its joint, so the joints stretch and fold.
    """
    from cagetrack.synth.figures import capsule_union

    parts = [((0, 0.95, 0), (0, 1.35, 0), 0.15), ((0, 1.6, 0), (0, 1.6, 0), 0.1),
             ((0, 1.35, 0), (0, 1.6, 0), 0.05)]
    parts += [((s * 0.1, 0.1, 0), (s * 0.1, 0.95, 0), 0.07) for s in (-1, 1)]
    parts += [((s * 0.24, 1.38, 0), (s * 0.25, 0.8, 0), 0.05) for s in (-1, 1)]
    parts += [((0, 1.3, 0), (s * 0.24, 1.38, 0), 0.06) for s in (-1, 1)]     # shoulders
    v, f = capsule_union(parts, box=((-0.4, -0.05, -0.25), (0.4, 1.8, 0.25)), voxel=0.015)

    def smooth(s):
        s = np.clip(s, 0.0, 1.0)
        return s * s * (3 - 2 * s)

    side = np.sign(v[:, 0])
    leg = smooth((0.95 - v[:, 1]) / 0.15)
    arm = smooth((1.38 - v[:, 1]) / 0.15) * smooth((np.abs(v[:, 0]) - 0.15) / 0.04)
    phase = np.sin(2 * np.pi * np.arange(frames) / frames)[:, None]
    out = np.repeat(v[None], frames, axis=0)
    for weight, pivot, amplitude in ((leg, 0.95, 0.6), (arm, 1.38, -0.8)):
        angle = amplitude * phase * side * weight                # (frames, m)
        y, z = out[..., 1] - pivot, out[..., 2]
        out[..., 1] = pivot + np.cos(angle) * y - np.sin(angle) * z
        out[..., 2] = np.sin(angle) * y + np.cos(angle) * z
    return v, f, out


def load_case(template: str, cache: Path):
    """(template vertices, faces, frames) for ``crane/N`` or ``figure``."""
    if template == "figure":
        return synthetic_figure()
    seq, faces = crane_sequence(cache)
    return seq[int(template.split("/")[1])], faces, seq


def subspace_error(weights: np.ndarray, seq: np.ndarray, diag: float) -> tuple[float, float]:
    """RMS (% of diag) and max (cm) of the least-squares projection of all frames onto span(H)."""
    from cagetrack.coords.subspace import subspace_projection

    dist = np.linalg.norm(seq - subspace_projection(weights, seq), axis=2)
    return 100 * np.sqrt(np.mean(dist ** 2)) / diag, 100 * dist.max()


def peak_rss_mb() -> float:
    """This process's peak resident memory, MB: VmHWM belongs to the address space, so
    unlike ru_maxrss it does not carry over the forking parent's size across exec."""
    with open("/proc/self/status", encoding="ascii") as fh:
        kb = next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:"))
    return kb / 1024
