# cagetrack: cage-based tracking of performance animation (Savoye & Franco 2010).
#
#   snakemake --cores 2                          # the embedded synthetic capture
#   snakemake --cores 2 --config capture=PATH    # any capture folder
#
# Stages exchange files under results/<capture>/; logs go to logs/<capture>/ and
# benchmarks to benchmarks/<capture>/. Per-frame stages run in chunks of frames.

import sys
from pathlib import Path

import yaml
from snakemake.utils import min_version, validate

min_version("8.0")


configfile: Path(workflow.basedir) / "config" / "config.yaml"


validate(config, Path(workflow.basedir) / "schemas" / "config.schema.yaml")

SYNTHETIC = config["capture"] == "synthetic"
if SYNTHETIC:
    NAME = "synthetic"
    CAPTURE_DIR = f"results/{NAME}/capture"
else:
    CAPTURE_DIR = str(Path(config["capture"]).resolve())
    _manifest = Path(CAPTURE_DIR) / "capture.yaml"
    if not _manifest.is_file():
        raise WorkflowError(f"{_manifest}: not found: a capture folder needs capture.yaml")
    NAME = yaml.safe_load(_manifest.read_text())["name"]

OUT = f"results/{NAME}"
LOGS = f"logs/{NAME}"
BENCH = f"benchmarks/{NAME}"


# The software of every rule (used with --software-deployment-method conda).
ENV = "stages/envs/cagetrack.yaml"


wildcard_constraints:
    chunk=r"\d+-\d+",


def capture_info():
    """capture.json of the check stage (a checkpoint: its frames shape the DAG)."""
    import json

    with open(checkpoints.check_capture.get().output[0]) as fh:
        return json.load(fh)


def chunks():
    """Chunks of consecutive frames, named FIRST-LAST with four digits."""
    frames = capture_info()["frames"]
    size = config["frames_per_job"]
    return [f"{c[0]:04d}-{c[-1]:04d}" for c in
            (frames[i : i + size] for i in range(0, len(frames), size))]


def chunk_frames(wildcards):
    first, last = (int(x) for x in wildcards.chunk.split("-"))
    return f"{first}-{last}"


def overlay_frames(wildcards):
    """The chunk's share of the evenly spaced overlay frames, as a frame list."""
    frames = capture_info()["frames"]
    count = min(config["overlay_frames"], len(frames))
    picked = {frames[round(i * (len(frames) - 1) / max(count - 1, 1))] for i in range(count)}
    first, last = (int(x) for x in wildcards.chunk.split("-"))
    return ",".join(str(f) for f in sorted(picked) if first <= f <= last)


def overlay_cameras():
    """The overlay_cameras setting as the score stage's argument: "all" or "1,5"."""
    chosen = config["overlay_cameras"]
    return chosen if chosen == "all" else ",".join(str(c) for c in chosen)


def stage(name):
    """Command line of a stage script: run by the interpreter that runs Snakemake, from
    this repository, so the workflow works from any --directory without an active venv."""
    return f"{sys.executable} {Path(workflow.basedir) / 'stages' / name}.py"


def per_chunk(pattern):
    return lambda wildcards: expand(pattern, chunk=chunks())


rule all:
    input:
        f"{OUT}/summary.json",
        f"{OUT}/report/index.html",


rule synthetic_capture:
    output:
        directory(f"results/synthetic/capture"),
    params:
        run=stage("synth_capture"),
    conda:
        ENV
    log:
        "logs/synthetic/synthetic_capture.log",
    shell:
        "{params.run} --out {output} 2> {log}"


checkpoint check_capture:
    input:
        CAPTURE_DIR,
    output:
        f"{OUT}/capture.json",
    params:
        run=stage("check_capture"),
    conda:
        ENV
    log:
        f"{LOGS}/check_capture.log",
    benchmark:
        f"{BENCH}/check_capture.tsv"
    shell:
        "{params.run} --capture {input} --out {output} 2> {log}"


rule prepare_cage:
    input:
        rules.check_capture.output,
    output:
        cage=f"{OUT}/cage/cage.obj",
        report=f"{OUT}/cage/cage.json",
    params:
        run=stage("prepare_cage"),
        vertices=config["cage_vertices"],
        clearance=config["cage_clearance"],
        motion="--motion" if config["cage_from_motion"] else "--no-motion",
        reference=config["cage_reference"],
    resources:
        mem_mb=4000,
    conda:
        ENV
    log:
        f"{LOGS}/prepare_cage.log",
    benchmark:
        f"{BENCH}/prepare_cage.tsv"
    # BLAS on one thread: its matrices here are small, and spinning BLAS threads slowed a
    # QR 100x on a busy machine.
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input}"
        " --cage-vertices {params.vertices} --clearance {params.clearance}"
        " {params.motion} --reference {params.reference}"
        " --out-cage {output.cage} --out-report {output.report} 2> {log}"


rule tetrahedralize:
    input:
        rules.prepare_cage.output.cage,
    output:
        f"{OUT}/cage/tetmesh.h5",
    params:
        run=stage("tetrahedralize"),
        edge=config["tet_edge_length"],
        refinements=config["tet_refinements"],
        stop=config["tet_stop_energy"],
    threads: 2
    resources:
        mem_mb=4000,
    conda:
        ENV
    log:
        f"{LOGS}/tetrahedralize.log",
    benchmark:
        f"{BENCH}/tetrahedralize.tsv"
    shell:
        "{params.run} --cage {input} --edge-length {params.edge}"
        " --refinements {params.refinements} --stop-energy {params.stop}"
        " --threads {threads} --out {output} 2> {log}"


# Only harmonic coordinates need the tets.
HARMONIC = config["coordinates"] == "harmonic"


rule rig:
    input:
        capture=rules.check_capture.output,
        cage=rules.prepare_cage.output.cage,
        tets=rules.tetrahedralize.output if HARMONIC else [],
        report=rules.prepare_cage.output.report,
    output:
        f"{OUT}/rig/rig.h5",
    params:
        run=stage("rig"),
        coordinates=config["coordinates"],
        solver=config["solver"],
        tets=lambda wildcards, input: f"--tets {input.tets}" if input.tets else "",
    threads: 2
    resources:
        mem_mb=8000,
    conda:
        ENV
    log:
        f"{LOGS}/rig.log",
    benchmark:
        f"{BENCH}/rig.tsv"
    shell:
        "OMP_NUM_THREADS={threads} {params.run} --capture-json {input.capture}"
        " --cage {input.cage} {params.tets} --cage-report {input.report}"
        " --coordinates {params.coordinates}"
        " --solver {params.solver} --out {output}"
        " 2> {log}"


rule plan_fit:
    input:
        rig=rules.rig.output,
        capture=rules.check_capture.output,
        # An explicit constraint list is an input: editing it refits.
        constraints=[config["constraints_file"]] if config["constraints_file"] else [],
    output:
        f"{OUT}/fit/solver.h5",
    params:
        run=stage("plan_fit"),
        fraction=config["constraint_fraction"],
        strategy=config["constraint_strategy"],
        constraints=lambda wildcards, input: (
            f"--constraints-file {input.constraints}" if input.constraints else ""
        ),
        rotations="--rotations" if config["fit_rotations"] else "--no-rotations",
        loss=config["fit_loss"],
        huber=config["fit_huber_threshold"],
        iterations=config["fit_iterations"],
        temporal=config["fit_temporal_weight"],
        weight=config["laplacian_weight"],
        calibration=config["weight_calibration_frames"],
        seed=config["seed"],
    conda:
        ENV
    log:
        f"{LOGS}/plan_fit.log",
    benchmark:
        f"{BENCH}/plan_fit.tsv"
    shell:
        "OMP_NUM_THREADS=1 {params.run} --rig {input.rig} --capture-json {input.capture}"
        " --constraint-fraction {params.fraction} --constraint-strategy {params.strategy}"
        " {params.constraints} --laplacian-weight {params.weight}"
        " --calibration-frames {params.calibration} {params.rotations} --loss {params.loss}"
        " --huber-threshold {params.huber} --fit-iterations {params.iterations}"
        " --temporal-weight {params.temporal} --seed {params.seed} --out {output} 2> {log}"


rule fit:
    input:
        capture=rules.check_capture.output,
        solver=rules.plan_fit.output,
    output:
        f"{OUT}/fit/cages_{{chunk}}.h5",
    params:
        run=stage("fit"),
        frames=chunk_frames,
    conda:
        ENV
    log:
        f"{LOGS}/fit/{{chunk}}.log",
    benchmark:
        f"{BENCH}/fit/{{chunk}}.tsv"
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --solver {input.solver} --frames {params.frames} --out {output} 2> {log}"


rule regenerate:
    input:
        rig=rules.rig.output,
        cages=rules.fit.output,
    output:
        directory(f"{OUT}/regenerated/{{chunk}}"),
    params:
        run=stage("regenerate"),
    conda:
        ENV
    log:
        f"{LOGS}/regenerate/{{chunk}}.log",
    benchmark:
        f"{BENCH}/regenerate/{{chunk}}.tsv"
    shell:
        "OMP_NUM_THREADS=1 {params.run} --rig {input.rig} --cages {input.cages}"
        " --out {output} 2> {log}"


rule score:
    input:
        capture=rules.check_capture.output,
        regenerated=rules.regenerate.output,
    output:
        directory(f"{OUT}/scores/{{chunk}}"),
    params:
        run=stage("score"),
        frames=chunk_frames,
        overlays=overlay_frames,
        cameras=overlay_cameras(),
    conda:
        ENV
    log:
        f"{LOGS}/score/{{chunk}}.log",
    benchmark:
        f"{BENCH}/score/{{chunk}}.tsv"
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --regenerated {input.regenerated} --frames {params.frames}"
        " --overlay-frames '{params.overlays}' --overlay-cameras '{params.cameras}'"
        " --out {output} 2> {log}"


rule export:
    input:
        capture=rules.check_capture.output,
        rig=rules.rig.output,
        cages=per_chunk(f"{OUT}/fit/cages_{{chunk}}.h5"),
    output:
        animation=f"{OUT}/export/cage_animation.h5",
        usd=f"{OUT}/export/cage_animation.usd",
        sequence=directory(f"{OUT}/export/sequence"),
    params:
        run=stage("export"),
        sequence_format=config["sequence_format"],
    conda:
        ENV
    log:
        f"{LOGS}/export.log",
    benchmark:
        f"{BENCH}/export.tsv"
    shell:
        "{params.run} --capture-json {input.capture} --rig {input.rig}"
        " --cages {input.cages} --out {output.animation} --usd {output.usd}"
        " --sequence {output.sequence} --sequence-format {params.sequence_format} 2> {log}"


rule report:
    input:
        capture=rules.check_capture.output,
        cage=rules.prepare_cage.output.report,
        rig=rules.rig.output,
        solver=rules.plan_fit.output,
        animation=rules.export.output.animation,
        usd=rules.export.output.usd,
        scores=per_chunk(f"{OUT}/scores/{{chunk}}"),
        b_check=f"{BENCH}/check_capture.tsv",
        # The report's "prepare_cage" time includes the tets.
        b_prepare=[f"{BENCH}/prepare_cage.tsv"]
        + ([f"{BENCH}/tetrahedralize.tsv"] if HARMONIC else []),
        b_rig=f"{BENCH}/rig.tsv",
        b_plan=f"{BENCH}/plan_fit.tsv",
        b_fit=per_chunk(f"{BENCH}/fit/{{chunk}}.tsv"),
        b_regenerate=per_chunk(f"{BENCH}/regenerate/{{chunk}}.tsv"),
        b_score=per_chunk(f"{BENCH}/score/{{chunk}}.tsv"),
        b_export=f"{BENCH}/export.tsv",
    output:
        summary=f"{OUT}/summary.json",
        metrics=f"{OUT}/metrics.csv",
        metrics_sidecar=f"{OUT}/metrics.csv.json",
        camera_metrics=f"{OUT}/camera_metrics.csv",
        camera_metrics_sidecar=f"{OUT}/camera_metrics.csv.json",
        html=f"{OUT}/report/index.html",
    params:
        run=stage("report"),
        worst=config["report_worst_views"],
    conda:
        ENV
    log:
        f"{LOGS}/report.log",
    benchmark:
        f"{BENCH}/report.tsv"
    shell:
        "{params.run} --capture-json {input.capture} --cage-report {input.cage}"
        " --rig {input.rig} --solver {input.solver} --animation {input.animation}"
        " --usd {input.usd} --worst-views {params.worst}"
        " --scores {input.scores} --bench-check {input.b_check}"
        " --bench-prepare {input.b_prepare} --bench-rig {input.b_rig}"
        " --bench-fit {input.b_plan} {input.b_fit} --bench-regenerate {input.b_regenerate}"
        " --bench-score {input.b_score} --bench-export {input.b_export}"
        " --summary {output.summary} --metrics {output.metrics}"
        " --camera-metrics {output.camera_metrics} --html {output.html}"
        " 2> {log}"
