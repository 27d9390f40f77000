# The capture: the embedded synthetic one made on demand, and the check of any capture
# folder, whose capture.json (a checkpoint) shapes the DAG.


rule synthetic_capture:
    output:
        directory("results/synthetic/capture"),
    log:
        "logs/synthetic/synthetic_capture.log",
    params:
        run=stage("synth_capture"),
    shell:
        "{params.run} --out {output} 2> {log}"


checkpoint check_capture:
    input:
        CAPTURE_DIR,
    output:
        f"{OUT}/capture.json",
    log:
        f"{LOGS}/check_capture.log",
    benchmark:
        f"{BENCH}/check_capture.tsv"
    threads: 2
    params:
        run=stage("check_capture"),
    shell:
        "{params.run} --capture {input} --threads {threads} --out {output} 2> {log}"
