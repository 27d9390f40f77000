# Track mode (a capture without meshes): every frame's cage from the observations. The
# frames are sequential, so each chunk starts from the chunk before it: the chunks form a
# chain in the DAG, and --forcerun track redoes the chain and what depends on it.


rule track:
    input:
        capture=capture_json(),
        sources=track_sources,
        rig=rules.rig.output,
        previous=previous_track,
    output:
        f"{OUT}/track/cages_{{chunk}}.h5",
    log:
        f"{LOGS}/track/{{chunk}}.log",
    benchmark:
        f"{BENCH}/track/{{chunk}}.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("track"),
        runtime=runtime("track"),
    params:
        run=stage("track"),
        frames=chunk_frames,
        previous=lambda wildcards, input: (
            f"--previous {input.previous}" if input.previous else ""
        ),
        settings=stage_settings("track"),
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture} --rig {input.rig}"
        " --frames {params.frames} {params.previous} --settings {params.settings}"
        " --out {output} 2> {log}"
