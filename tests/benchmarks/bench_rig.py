"""Benchmark of the prepare-cage and rig stages (issue 3). Prints tables.

    python tests/benchmarks/bench_rig.py                 # crane/0, crane/95, figure
    python tests/benchmarks/bench_rig.py --static        # cages from the template alone
    python tests/benchmarks/bench_rig.py --convergence   # H against tet resolution
    python tests/benchmarks/bench_rig.py --scale         # 160k-vertex template, 300-vertex cage

Templates: ``crane/N`` takes crane frame N as the template and the whole sequence as the
motion; ``figure`` is a synthetic capsule figure (benchcases.synthetic_figure). The cage
is made as the workflow makes it: the reference pose with the fewest limb contacts,
vertices weighed by the motion (``reference`` column: the frame it was built around).
``f32_*``: the subspace figures with H rounded to float32.

Every configuration runs in a fresh subprocess so its peak memory (VmHWM) is its own.
Times are medians over --repeat runs; BLAS is pinned to the threads given. The quality
figure is the cage subspace optimum: every frame projected by least squares onto
span(H) with all vertices, no regularization; RMS in % of the template's bounding-box
diagonal, max in cm (scene units are metres).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from benchcases import load_case, peak_rss_mb, subspace_error
from benchtable import table


def run_one(spec: dict) -> dict:
    """One configuration, in this process: build, check, tetrahedralize, solve.

    The cage is made as the workflow's prepare_cage makes it (build_sequence_cage with the
    frames of motion_frames, default clearance), unless ``spec["static"]``.
    """
    from cagetrack.cage.build import build_cage, build_sequence_cage
    from cagetrack.cage.check import check_cage
    from cagetrack.cage.motion import motion_frames
    from cagetrack.coords.tetmesh import tetrahedralize_cage
    from cagetrack.geom.mesh import bbox_diagonal
    from cagetrack.rig.build import build_harmonic_rig, build_mean_value_rig

    template, faces, seq = load_case(spec["template"], Path(spec["cache"]))
    if spec.get("subdivide"):
        template, faces = subdivided(template, faces, spec["subdivide"])
        seq = None
    diag = bbox_diagonal(template)
    out = {"template_vertices": int(template.shape[0])}
    t = time.perf_counter()
    if seq is None or spec.get("static"):
        cv, cf = build_cage(template, faces, target_vertices=spec["cage_vertices"])
        model = template
    else:
        picks = motion_frames(seq.shape[0])
        cv, cf, index, _ = build_sequence_cage(template, faces, seq[picks],
                                               target_vertices=spec["cage_vertices"])
        model = template if index is None else seq[picks[index]]
        out["reference"] = "template" if index is None else int(picks[index])
    out["cage_s"] = time.perf_counter() - t
    t = time.perf_counter()
    report = check_cage(cv, cf, model_vertices=model)
    out["check_s"] = time.perf_counter() - t
    out.update(cage_vertices=int(cv.shape[0]), genus=report["genus"],
               clearance_pct=100 * report["min_clearance"] / diag)
    if spec["coordinates"] == "harmonic":
        t = time.perf_counter()
        mesh = tetrahedralize_cage(cv, cf, edge_length=spec["edge_length"],
                                   stop_energy=spec["stop_energy"], threads=spec["threads"])
        out["tet_s"] = time.perf_counter() - t
        t = time.perf_counter()
        rig = build_harmonic_rig(mesh, cv, cf, model, faces, solver=spec["solver"])
        out["weights_s"] = time.perf_counter() - t
    else:
        out["tet_s"] = 0.0
        t = time.perf_counter()
        rig = build_mean_value_rig(cv, cf, model, faces)
        out["weights_s"] = time.perf_counter() - t
    out.update({k: rig.checks.get(k) for k in ("tet_vertices", "max_row_sum_error",
                                                 "linear_precision_error_pct_diag",
                                                 "min_weight")})
    if seq is not None:
        out["subspace_rms_pct"], out["subspace_max_cm"] = subspace_error(rig.weights, seq, diag)
        if spec.get("float32"):
            out["f32_rms_pct"], out["f32_max_cm"] = subspace_error(
                rig.weights.astype(np.float32).astype(np.float64), seq, diag)
    out["peak_mb"] = peak_rss_mb()
    if spec.get("save"):
        np.save(spec["save"], rig.weights)
    return out


def subdivided(vertices, faces, times):
    """Midpoint subdivision, ``times`` passes (4x the faces each): a big template."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertices, faces))
    for _ in range(times):
        ms.meshing_surface_subdivision_midpoint(iterations=1,
                                                threshold=pymeshlab.PercentageValue(0))
    mesh = ms.current_mesh()
    return (np.asarray(mesh.vertex_matrix(), dtype=np.float64),
            np.asarray(mesh.face_matrix(), dtype=np.int64))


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
    parser.add_argument("--templates", default="crane/0,crane/95,figure",
                        help="crane/N (frame N is the template) or figure, comma separated")
    parser.add_argument("--static", action="store_true",
                        help="cage from the template alone (no motion, no reference choice)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--edge-length", type=float, default=0.02)
    parser.add_argument("--stop-energy", type=float, default=10.0)
    parser.add_argument("--solver", default="cholespy")
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "crane.npy",
                        help="crane frames as one .npy (made on first use)")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(json.loads(args.one))))
        return
    base = {"cage_vertices": 141, "edge_length": args.edge_length, "static": args.static,
            "stop_energy": args.stop_energy, "solver": args.solver, "threads": args.threads,
            "template": "crane/0", "cache": str(args.cache)}
    if args.convergence:
        rows, previous = [], None
        for edge in (0.04, 0.03, 0.025, 0.02, 0.015, 0.0125):
            save = str(Path(tempfile.gettempdir()) / f"bench_rig_H_{edge}.npy")
            row = in_subprocess({**base, "coordinates": "harmonic", "edge_length": edge,
                                 "save": save}, args.threads)
            weights = np.load(save)
            if previous is not None and previous.shape == weights.shape:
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
                spec = {**base, "subdivide": subdivide, "cage_vertices": cage,
                        "coordinates": coords}
                rows.append({"coordinates": coords, **median_run(spec, 1)})
        print(table(rows, ["coordinates", "template_vertices", "cage_vertices", "tet_vertices",
                           "cage_s", "check_s", "tet_s", "weights_s", "total_s", "peak_mb",
                           "max_row_sum_error", "linear_precision_error_pct_diag"]))
        return
    rows = []
    for template in args.templates.split(","):
        for coords in ("harmonic", "mean_value"):
            spec = {**base, "template": template, "coordinates": coords,
                    "float32": coords == "harmonic"}
            rows.append({"template": template, "coordinates": coords,
                         **median_run(spec, args.repeat)})
    print(table(rows, ["template", "coordinates", "reference", "cage_vertices", "genus",
                       "clearance_pct", "tet_vertices", "cage_s", "check_s", "tet_s",
                       "weights_s", "total_s", "peak_mb", "max_row_sum_error",
                       "linear_precision_error_pct_diag", "min_weight", "subspace_rms_pct",
                       "subspace_max_cm", "f32_rms_pct", "f32_max_cm"]))


if __name__ == "__main__":
    main()
