"""Measure the paper's Fig. 5: the fit's vertex error against the share of constrained
vertices, each share's constraints and weight chosen as plan_fit chooses them."""

import argparse
from dataclasses import asdict
from pathlib import Path

import numpy as np

from cagetrack import settings
from cagetrack.capture import evenly_spaced, evenly_spaced_indices, load_capture
from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack.fit import (FRACTIONS, FitOptions, accuracy_curve, least_constraints,
                           write_accuracy_curve)
from cagetrack.io import read_json
from cagetrack.rig import read_rig


def main(args):
    fit = settings.block("fit", args.settings)
    settings.check("report", {"accuracy_frames": args.frame_count})
    info = read_json(args.capture_json)
    capture = load_capture(info["root"])
    if capture.mode != "fit":
        raise InputError(capture.root / "capture.yaml", "has no meshes: the accuracy curve "
                                                        "measures fits to meshes (fit mode)")
    rig = read_rig(args.rig)
    m = rig.weights.shape[0]
    positions = evenly_spaced_indices(len(capture.frames), args.frame_count)
    frames = [capture.frames[i] for i in positions]
    needs_calibration = (fit["laplacian_weight"] == "auto"
                         or fit["constraint_strategy"] == "adaptive")
    calibration = (evenly_spaced(capture.frames, fit["calibration_frames"])
                   if needs_calibration else [])
    meshes = {f: capture.read_frame(f, expect_vertices=m) for f in sorted({*frames, *calibration})}
    options = FitOptions.from_settings(fit)
    rows = accuracy_curve(
        rig, np.stack([meshes[f] for f in frames]),
        fractions=sorted({*FRACTIONS, fit["constraint_fraction"]}),
        strategy=fit["constraint_strategy"], seed=fit["seed"], weight=fit["laplacian_weight"],
        options=options, positions=positions,
        calibration=np.stack([meshes[f] for f in calibration]) if calibration else None,
        diagonal=info["template_diagonal"])
    write_accuracy_curve(args.out, {
        "capture": info["name"], "units": info["units"], "frames": frames,
        "sequence_frames": len(capture.frames), "calibration_frames": calibration,
        "template_diagonal": info["template_diagonal"],
        "strategy": fit["constraint_strategy"], "seed": fit["seed"],
        "laplacian_weight": fit["laplacian_weight"], "options": asdict(options),
        "minimum_constraints": least_constraints(rig), "rows": rows})
    log.info("RMS error on %d of %d frames, %% of the diagonal, by share of constraints: %s",
             len(frames), len(capture.frames), ", ".join(
                 f"{100 * r['fraction']:g}% {r['rms_error_pct_diag']:.3f}" for r in rows))


parser = argparse.ArgumentParser(prog="accuracy_curve", description=__doc__)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--capture-json", required=True, type=Path)
settings.add_option(parser, "fit")
parser.add_argument("--frame-count", type=int,
                    default=settings.block_defaults("report")["accuracy_frames"],
                    help="frames measured, evenly spaced (setting report.accuracy_frames)")
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
