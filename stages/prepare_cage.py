"""Prepare the cage: take the capture's or build one, and validate it.

In track mode (no meshes in correspondence) a generated cage is built around the template
alone. Otherwise a generated cage is built around the reference pose: the template, or with
the setting ``reference: auto`` the frame whose limbs touch least (``reference_frame`` in
the report; the rig stage computes the coordinates in that pose). A generated cage has the
template's genus and number of components, or the stage stops saying where it joins parts;
the report gives both (``template_genus``, ``template_components``, ``genus``,
``components``).
"""

import argparse
from pathlib import Path

import numpy as np

from cagetrack import settings
from cagetrack.cage import (build_cage, build_sequence_cage, check_cage, motion_frames,
                            surface_topology)
from cagetrack.capture import load_capture
from cagetrack.cli import keep_freed_memory, log, run
from cagetrack.geom import bbox_diagonal
from cagetrack.io import read_json, read_mesh, write_json, write_mesh


def main(args):
    # The cage builder's numpy loops make and drop many arrays of about 1 to 10 MB.
    keep_freed_memory()
    cage_settings = settings.block("cage", args.settings)
    info = read_json(args.capture_json)
    capture = load_capture(info["root"])
    template, template_faces = read_mesh(capture.template_path)
    vertices = cage_settings["vertices"]
    clearance = cage_settings["clearance"] * bbox_diagonal(template)
    reference, model, extra = None, template, {}
    if capture.cage_path is not None:
        cage, cage_faces = read_mesh(capture.cage_path)
        source = str(capture.cage_path)
        log.info("using the capture's cage %s", source)
    elif capture.mode == "track":
        # No frames in correspondence to learn the motion from: the template alone.
        log.info("building a cage of about %d vertices around the template", vertices)
        cage, cage_faces = build_cage(template, template_faces, target_vertices=vertices,
                                      clearance=clearance, path=capture.template_path)
        source = "generated from the template"
    else:
        picks = [capture.frames[i] for i in motion_frames(len(capture.frames))]
        log.info("reading %d frames for the cage", len(picks))
        frames = np.stack([capture.read_frame(f, expect_vertices=template.shape[0])
                           for f in picks])
        log.info("building a cage of about %d vertices", vertices)
        motion = cage_settings["from_motion"]
        cage, cage_faces, index, extra = build_sequence_cage(
            template, template_faces, frames, target_vertices=vertices,
            clearance=clearance, motion=motion, reference=cage_settings["reference"],
            path=capture.template_path)
        if index is not None:
            reference, model = picks[index], frames[index]
            log.info("built around frame %d: %d limb contacts, the template has %d",
                     reference, extra["limb_contacts_reference"],
                     extra["limb_contacts_template"])
        source = f"generated, weighed by {len(frames)} frames" if motion else "generated"
    report = check_cage(cage, cage_faces, model_vertices=model,
                        path=capture.cage_path or args.out_cage)
    topology = surface_topology(template, template_faces)
    log.info("cage: %d vertices, genus %d (the template's %s), %.3g from the model at the "
             "closest", cage.shape[0], report["genus"], topology["genus"],
             report["min_clearance"])
    write_mesh(args.out_cage, cage, cage_faces)
    write_json(args.out_report, {"source": source, "reference_frame": reference, **extra,
                                 "template_genus": topology["genus"],
                                 "template_components": topology["components"], **report})


parser = argparse.ArgumentParser(prog="prepare_cage", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
settings.add_option(parser, "cage")
parser.add_argument("--out-cage", required=True, type=Path)
parser.add_argument("--out-report", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
