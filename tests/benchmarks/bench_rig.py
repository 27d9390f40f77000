"""Benchmark of the prepare-cage and rig stages (issue 3). Prints tables.

    python tests/benchmarks/bench_rig.py                 # crane + a second template
    python tests/benchmarks/bench_rig.py --convergence   # H against tet resolution
    python tests/benchmarks/bench_rig.py --scale         # 100k-vertex template, 300-vertex cage

Every configuration runs in a fresh subprocess so its peak memory (ru_maxrss) is its own.
Times are medians over --repeat runs; BLAS is pinned to the threads given. The quality
figure is the cage subspace optimum: every frame projected by least squares onto
span(H) with all vertices, no regularization; RMS in % of the template's bounding-box
diagonal, max in cm (scene units are metres).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from benchtable import table

CRANE = Path(__file__).resolve().parents[3] / "shared" / "data" / "crane" / "meshes"


def load_sequence(first_template: int, frames: int) -> tuple[np.ndarray, np.ndarray]:
    from cagetrack.meshio import read_mesh

    _, faces = read_mesh(CRANE / "mesh_0000.obj")
    order = [first_template] + [f for f in range(frames) if f != first_template]
    return np.stack([read_mesh(CRANE / f"mesh_{f:04d}.obj")[0] for f in order]), faces


def subspace_error(weights: np.ndarray, seq: np.ndarray) -> tuple[float, float]:
    """RMS (% of diagonal) and max (cm) of the least-squares projection onto span(H)."""
    from cagetrack.geometry import bbox_diagonal

    m = weights.shape[0]
    coef = np.linalg.lstsq(weights, seq.transpose(1, 0, 2).reshape(m, -1), rcond=None)[0]
    fitted = (weights @ coef).reshape(m, seq.shape[0], 3).transpose(1, 0, 2)
    dist = np.linalg.norm(fitted - seq, axis=2)
    return 100 * np.sqrt(np.mean(dist ** 2)) / bbox_diagonal(seq[0]), 100 * dist.max()


def run_one(spec: dict) -> dict:
    """One configuration, in this process: build, check, tetrahedralize, solve."""
    from cagetrack.cage_build import build_cage
    from cagetrack.cage_check import check_cage
    from cagetrack.geometry import bbox_diagonal
    from cagetrack.rig import build_harmonic_rig, build_mean_value_rig
    from cagetrack.tetmesh import tetrahedralize_cage

    seq, faces = load_sequence(spec["template"], spec["frames"])
    if spec.get("subdivide"):
        import pymeshlab

        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(seq[0], faces))
        for _ in range(spec["subdivide"]):
            ms.meshing_surface_subdivision_midpoint(iterations=1, threshold=pymeshlab.PercentageValue(0))
        seq = ms.current_mesh().vertex_matrix()[None]
        faces = ms.current_mesh().face_matrix()
    template = seq[0]
    out = {"template_vertices": int(template.shape[0])}
    t = time.perf_counter()
    cv, cf = build_cage(template, faces, target_vertices=spec["cage_vertices"],
                        clearance=0.01 * bbox_diagonal(template))
    out["cage_s"] = time.perf_counter() - t
    t = time.perf_counter()
    report = check_cage(cv, cf, model_vertices=template)
    out["check_s"] = time.perf_counter() - t
    out.update(cage_vertices=int(cv.shape[0]), genus=report["genus"],
               clearance_cm=100 * report["min_clearance"])
    if spec["coordinates"] == "harmonic":
        t = time.perf_counter()
        mesh = tetrahedralize_cage(cv, cf, edge_length=spec["edge_length"],
                                   stop_energy=spec["stop_energy"], threads=spec["threads"])
        out["tet_s"] = time.perf_counter() - t
        t = time.perf_counter()
        rig = build_harmonic_rig(mesh, cv, cf, template, faces, solver=spec["solver"])
        out["weights_s"] = time.perf_counter() - t
    else:
        out["tet_s"] = 0.0
        t = time.perf_counter()
        rig = build_mean_value_rig(cv, cf, template, faces)
        out["weights_s"] = time.perf_counter() - t
    out.update({k: rig.checks.get(k) for k in ("tet_vertices", "max_row_sum_error",
                                                 "linear_precision_error_pct_diag",
                                                 "min_weight")})
    if seq.shape[0] > 1:
        out["subspace_rms_pct"], out["subspace_max_cm"] = subspace_error(rig.weights, seq)
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    if spec.get("save"):
        np.save(spec["save"], rig.weights)
    return out


def in_subprocess(spec: dict, threads: int) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "OPENBLAS_NUM_THREADS": str(threads)}
    proc = subprocess.run([sys.executable, __file__, "--one", json.dumps(spec)], env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def median_run(spec: dict, repeat: int) -> dict:
    runs = [in_subprocess(spec, spec["threads"]) for _ in range(repeat)]
    out = dict(runs[0])
    for key in ("cage_s", "check_s", "tet_s", "weights_s", "peak_mb"):
        out[key] = float(np.median([r[key] for r in runs]))
    out["total_s"] = out["cage_s"] + out["check_s"] + out["tet_s"] + out["weights_s"]
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--convergence", action="store_true")
    parser.add_argument("--scale", action="store_true")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--edge-length", type=float, default=0.02)
    parser.add_argument("--stop-energy", type=float, default=50.0)
    parser.add_argument("--solver", default="cholespy")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(json.loads(args.one))))
        return
    base = {"frames": 175, "cage_vertices": 141, "edge_length": args.edge_length,
            "stop_energy": args.stop_energy, "solver": args.solver, "threads": args.threads,
            "template": 0}
    if args.convergence:
        rows, previous = [], None
        for edge in (0.04, 0.03, 0.025, 0.02, 0.015, 0.0125):
            save = f"/tmp/bench_rig_H_{edge}.npy"
            row = in_subprocess({**base, "coordinates": "harmonic", "edge_length": edge,
                                 "save": save}, args.threads)
            weights = np.load(save)
            if previous is not None:
                diff = np.abs(weights - previous)
                row["max_dH"], row["mean_dH"] = float(diff.max()), float(diff.mean())
            previous = weights
            rows.append({"edge_length": edge, **row})
        print(table(rows, ["edge_length", "tet_vertices", "tet_s", "weights_s", "max_dH",
                           "mean_dH", "min_weight", "subspace_rms_pct", "subspace_max_cm"]))
        return
    if args.scale:
        rows = []
        for subdivide, cage in ((0, 141), (0, 300), (1, 300), (2, 300)):
            for coords in ("harmonic", "mean_value"):
                spec = {**base, "frames": 1, "subdivide": subdivide, "cage_vertices": cage,
                        "coordinates": coords}
                rows.append({"coordinates": coords, **median_run(spec, 1)})
        print(table(rows, ["coordinates", "template_vertices", "cage_vertices", "tet_vertices",
                           "cage_s", "tet_s", "weights_s", "total_s", "peak_mb",
                           "max_row_sum_error", "linear_precision_error_pct_diag"]))
        return
    rows = []
    for template in (0, 95):
        for coords in ("harmonic", "mean_value"):
            spec = {**base, "template": template, "coordinates": coords}
            rows.append({"template": f"crane/{template}", "coordinates": coords,
                         **median_run(spec, args.repeat)})
    print(table(rows, ["template", "coordinates", "cage_vertices", "genus", "clearance_cm",
                       "tet_vertices", "cage_s", "check_s", "tet_s", "weights_s", "total_s",
                       "peak_mb", "max_row_sum_error", "linear_precision_error_pct_diag",
                       "min_weight", "subspace_rms_pct", "subspace_max_cm"]))


if __name__ == "__main__":
    main()
