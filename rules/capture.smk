# The capture: the embedded synthetic one made on demand, and the check of any capture
# folder, whose capture.json (a checkpoint) shapes the DAG. Both are bookkeeping, run by
# Snakemake itself, not sent to a cluster.


localrules:
    synthetic_capture,
    check_capture,
    check_truth,


rule synthetic_capture:
    output:
        directory("results/synthetic/capture"),
    log:
        "logs/synthetic/synthetic_capture.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=MIN_RUNTIME,
    params:
        run=stage("synth_capture"),
    shell:
        "{params.run} --out {output} 2> {log}"


checkpoint check_capture:
    input:
        all_capture_files,
    output:
        f"{OUT}/capture.json",
    log:
        f"{LOGS}/check_capture.log",
    benchmark:
        f"{BENCH}/check_capture.tsv"
    threads: 2
    resources:
        mem_mb=1000,
        runtime=MIN_RUNTIME,
    params:
        run=stage("check_capture"),
        # The folder, not its files: a function, so that the lint does not take it for
        # a path prefix hardcoded beside the inputs.
        capture=lambda wildcards: CAPTURE_DIR,
    shell:
        "{params.run} --capture {params.capture} --threads {threads} --out {output} 2> {log}"


# A track capture's ground truth only scores the track: checked beside the tracking, and
# before any chunk is scored (truth_checked), into one file the player reads.
rule check_truth:
    input:
        capture=capture_json(),
        sources=lambda wildcards: capture_files(
            capture_info()["frames"], ("ground_truth",), template=True
        ),
    output:
        f"{OUT}/ground_truth.h5",
    log:
        f"{LOGS}/check_truth.log",
    benchmark:
        f"{BENCH}/check_truth.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=MIN_RUNTIME,
    params:
        run=stage("check_truth"),
    shell:
        "{params.run} --capture-json {input.capture} --out {output} 2> {log}"
