# The exports of the cage animation, and the summary and report of the run.


rule export:
    input:
        capture=capture_json(),
        sources=lambda wildcards: capture_files(),
        rig=rules.rig.output,
        cages=per_chunk(CAGES),
    output:
        animation=f"{OUT}/export/cage_animation.h5",
        usd=f"{OUT}/export/cage_animation.usd",
        usd_rig=f"{OUT}/export/cage_rig.usda",
        glb=f"{OUT}/export/cage_rig.glb",
        sequence=directory(f"{OUT}/export/sequence"),
    log:
        f"{LOGS}/export.log",
    benchmark:
        f"{BENCH}/export.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("export"),
        runtime=runtime("export"),
    params:
        run=stage("export"),
        settings=stage_settings("export"),
    shell:
        "OMP_NUM_THREADS={threads} {params.run} --capture-json {input.capture}"
        " --rig {input.rig} --cages {input.cages} --out {output.animation}"
        " --usd {output.usd} --usd-rig {output.usd_rig} --glb {output.glb}"
        " --sequence {output.sequence} --settings {params.settings} 2> {log}"


rule report:
    input:
        capture=capture_json(),
        # The worst views are drawn on the capture's images: which ones, the scores say.
        sources=lambda wildcards: capture_files(
            capture_info()["frames"], ("images",), calibration=True
        ),
        cage=rules.prepare_cage.output.report,
        rig=rules.rig.output,
        # How the cages were made: the fit's solver, or the tracker's first chunk.
        made_by=rules.plan_fit.output if MODE == "fit" else per_chunk(CAGES),
        player=f"{OUT}/report/player.json",
        animation=rules.export.output.animation,
        usd=rules.export.output.usd,
        usd_rig=rules.export.output.usd_rig,
        glb=rules.export.output.glb,
        scores=per_chunk(f"{OUT}/scores/{{chunk}}"),
        # The check's time includes the ground truth's, in track mode.
        b_check=lambda wildcards: [f"{BENCH}/check_capture.tsv"]
        + [f"{BENCH}/check_truth.tsv" for _ in truth_checked(wildcards)],
        # The report's "prepare_cage" time includes the tets.
        b_prepare=[f"{BENCH}/prepare_cage.tsv"]
        + ([f"{BENCH}/tetrahedralize.tsv"] if HARMONIC else []),
        b_rig=f"{BENCH}/rig.tsv",
        b_plan=[f"{BENCH}/plan_fit.tsv"] if MODE == "fit" else [],
        b_fit=per_chunk(f"{BENCH}/{MODE}/{{chunk}}.tsv"),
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
    log:
        f"{LOGS}/report.log",
    benchmark:
        f"{BENCH}/report.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("report"),
        runtime=runtime("report"),
    params:
        run=stage("report"),
        settings=stage_settings("report"),
        made_by=lambda wildcards, input: (
            f"--solver {input.made_by}"
            if MODE == "fit"
            else f"--track {' '.join(input.made_by)}"
        ),
    shell:
        "{params.run} --capture-json {input.capture} --cage-report {input.cage}"
        " --rig {input.rig} {params.made_by} --animation {input.animation}"
        " --usd {input.usd} --usd-rig {input.usd_rig} --glb {input.glb}"
        " --settings {params.settings}"
        " --scores {input.scores} --bench-check {input.b_check}"
        " --bench-prepare {input.b_prepare} --bench-rig {input.b_rig}"
        " --bench-fit {input.b_plan} {input.b_fit} --bench-regenerate {input.b_regenerate}"
        " --bench-score {input.b_score} --bench-export {input.b_export}"
        " --summary {output.summary} --metrics {output.metrics}"
        " --camera-metrics {output.camera_metrics} --html {output.html}"
        " --player-stats {input.player} 2> {log}"
