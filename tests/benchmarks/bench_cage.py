"""Benchmark of the cage construction (issue 3). Prints a table.

    python tests/benchmarks/bench_cage.py                           # crane 0, 25, 95, 135 + figure
    python tests/benchmarks/bench_cage.py --harmonic                # + harmonic coordinates
    python tests/benchmarks/bench_cage.py --previous 8db8743        # + recipe of a revision
    python tests/benchmarks/bench_cage.py --templates 0,35 --methods motion

Methods: ``static`` is ``build_cage`` on the template alone; ``motion`` passes the whole
sequence (``frames=``), so the cage spends its vertices where the motion is least rigid;
``previous`` is ``build_cage`` as of the git revision given with ``--previous`` (loaded
with ``git show``). Each method uses its own default clearance unless ``--clearance``.
Templates are crane frames (``crane/N``: frame N is the template, the whole sequence is
the motion) and a synthetic figure (``figure``: capsule limbs, the legs 6 cm apart, the
arms 4 cm off the torso, swinging; made with MeshLab's implicit surface).

Columns: cage vertices, genus, components, least model-to-cage distance (% of the
template's bounding-box diagonal), cage volume over model volume, build seconds (one run,
in a fresh subprocess, so MeshLab starts clean), and the quality figure, the cage
subspace optimum: every frame projected by least squares onto span(H), all vertices, no
regularization; RMS in % of the template's diagonal, max in cm (scene units are metres).
``mvc_*`` with mean value coordinates, ``harm_*`` with harmonic coordinates (fTetWild at
``--edge-length``) for the methods listed in ``--harmonic-methods``.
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

from benchcases import load_case, subspace_error
from benchtable import table

REPO = Path(__file__).resolve().parents[2]


def previous_build_cage(revision: str):
    """``build_cage`` of a git revision, imported from ``git show`` output."""
    import importlib.util

    source = subprocess.run(["git", "-C", str(REPO), "show",
                             f"{revision}:cagetrack/cage_build.py"],
                            capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / f"cage_build_{revision}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build_cage


def run_one(spec: dict) -> dict:
    """One (method, template), in this process: build, check, rig, subspace figures."""
    from cagetrack.cage.build import build_cage
    from cagetrack.cage.check import check_cage
    from cagetrack.coords.tetmesh import tetrahedralize_cage
    from cagetrack.geom.mesh import bbox_diagonal, mesh_volume
    from cagetrack.rig.build import build_harmonic_rig, build_mean_value_rig

    template, faces, seq = load_case(spec["template"], Path(spec["cache"]))
    diag = bbox_diagonal(template)
    if spec["method"] == "previous":
        build, kwargs = previous_build_cage(spec["revision"]), {}
    else:
        build = build_cage
        kwargs = {"frames": seq} if spec["method"] == "motion" else {}
    if spec["clearance"] is not None:
        kwargs["clearance"] = spec["clearance"] * diag
    start = time.perf_counter()
    cv, cf = build(template, faces, target_vertices=spec["cage_vertices"], **kwargs)
    out = {"build_s": time.perf_counter() - start}
    report = check_cage(cv, cf, model_vertices=template)
    out.update(cage_vertices=report["vertices"], genus=report["genus"],
               components=report["components"],
               clearance_pct=100 * report["min_clearance"] / diag,
               volume_ratio=report["volume"] / float(mesh_volume(template, faces)))
    rig = build_mean_value_rig(cv, cf, template, faces)
    out["mvc_rms_pct"], out["mvc_max_cm"] = subspace_error(rig.weights, seq, diag)
    if spec["harmonic"]:
        start = time.perf_counter()
        mesh = tetrahedralize_cage(cv, cf, edge_length=spec["edge_length"],
                                   threads=spec["threads"])
        rig = build_harmonic_rig(mesh, cv, cf, template, faces, solver=spec["solver"])
        out["rig_s"] = time.perf_counter() - start
        out["harm_rms_pct"], out["harm_max_cm"] = subspace_error(rig.weights, seq, diag)
    return out


def in_subprocess(spec: dict) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": str(spec["threads"]),
           "OPENBLAS_NUM_THREADS": str(spec["threads"])}
    proc = subprocess.run([sys.executable, __file__, "--one", json.dumps(spec)], env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1][:60]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--templates", default="0,25,95,135",
                        help="crane frames used as template, comma-separated")
    parser.add_argument("--no-figure", action="store_true", help="skip the synthetic figure")
    parser.add_argument("--methods", default="static,motion")
    parser.add_argument("--previous", metavar="REV", help="also benchmark build_cage at REV")
    parser.add_argument("--harmonic", action="store_true",
                        help="also harmonic coordinates for --harmonic-methods")
    parser.add_argument("--harmonic-methods", default="motion")
    parser.add_argument("--cage-vertices", type=int, default=141)
    parser.add_argument("--clearance", type=float,
                        help="fraction of the diagonal (default: each method's own)")
    parser.add_argument("--edge-length", type=float, default=0.02)
    parser.add_argument("--solver", default="cholespy")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--cache", type=Path,
                        default=Path(tempfile.gettempdir()) / "bench_cage_crane.npy",
                        help="crane frames as one .npy, made on first use")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(json.loads(args.one))))
        return
    methods = ([f"previous@{args.previous}"] if args.previous else [])
    methods += [m for m in args.methods.split(",") if m]
    templates = [f"crane/{t}" for t in args.templates.split(",") if t]
    templates += [] if args.no_figure else ["figure"]
    rows = []
    for template in templates:
        for method in methods:
            name, _, revision = method.partition("@")
            spec = {"template": template, "method": name, "revision": revision,
                    "cage_vertices": args.cage_vertices, "clearance": args.clearance,
                    "edge_length": args.edge_length,
                    "solver": args.solver, "threads": args.threads, "cache": str(args.cache),
                    "harmonic": args.harmonic and name in args.harmonic_methods.split(",")}
            rows.append({"method": method, "template": template, **in_subprocess(spec)})
            print(f"# {rows[-1]}", file=sys.stderr, flush=True)
    columns = ["method", "template", "cage_vertices", "genus", "components", "clearance_pct",
               "volume_ratio", "build_s", "mvc_rms_pct", "mvc_max_cm"]
    if args.harmonic:
        columns += ["rig_s", "harm_rms_pct", "harm_max_cm"]
    print(table(rows, columns + (["error"] if any("error" in r for r in rows) else [])))


if __name__ == "__main__":
    main()
