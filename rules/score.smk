# Scores per chunk: 3-D errors and silhouette overlap in every camera.


rule score:
    input:
        capture=capture_json(),
        sources=score_sources,
        truth=truth_checked,
        regenerated=rules.regenerate.output,
    output:
        directory(f"{OUT}/scores/{{chunk}}"),
    log:
        f"{LOGS}/score/{{chunk}}.log",
    benchmark:
        f"{BENCH}/score/{{chunk}}.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("score"),
        runtime=runtime("score"),
    params:
        run=stage("score"),
        frames=chunk_frames,
        overlays=overlay_frames,
        settings=stage_settings("score"),
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --regenerated {input.regenerated} --truth {input.truth} --frames {params.frames}"
        " --overlay-frames '{params.overlays}' --settings {params.settings}"
        " --out {output} 2> {log}"
