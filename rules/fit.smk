# The fit of eq. 3: planned once, then run per chunk of frames, and eq. 2 regenerating
# every frame's mesh.


rule plan_fit:
    input:
        rig=rules.rig.output,
        capture=capture_json(),
        sources=calibration_sources,
        # An explicit constraint list is an input: editing it refits.
        constraints=[CONSTRAINTS] if CONSTRAINTS else [],
    output:
        f"{OUT}/fit/solver.h5",
    log:
        f"{LOGS}/plan_fit.log",
    benchmark:
        f"{BENCH}/plan_fit.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("plan_fit"),
        runtime=runtime("plan_fit"),
    params:
        run=stage("plan_fit"),
        settings=stage_settings("fit"),
    shell:
        "OMP_NUM_THREADS=1 {params.run} --rig {input.rig} --capture-json {input.capture}"
        " --settings {params.settings} --out {output} 2> {log}"


rule fit:
    input:
        capture=capture_json(),
        sources=lambda wildcards: capture_files(
            chunk_table()[wildcards.chunk], ("meshes",)
        ),
        solver=rules.plan_fit.output,
    output:
        f"{OUT}/fit/cages_{{chunk}}.h5",
    log:
        f"{LOGS}/fit/{{chunk}}.log",
    benchmark:
        f"{BENCH}/fit/{{chunk}}.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("fit"),
        runtime=runtime("fit"),
    params:
        run=stage("fit"),
        frames=chunk_frames,
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --solver {input.solver} --frames {params.frames} --out {output} 2> {log}"


rule regenerate:
    input:
        rig=rules.rig.output,
        cages=CAGES,
    output:
        directory(f"{OUT}/regenerated/{{chunk}}"),
    log:
        f"{LOGS}/regenerate/{{chunk}}.log",
    benchmark:
        f"{BENCH}/regenerate/{{chunk}}.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("regenerate"),
        runtime=runtime("regenerate"),
    params:
        run=stage("regenerate"),
    shell:
        "OMP_NUM_THREADS=1 {params.run} --rig {input.rig} --cages {input.cages}"
        " --out {output} 2> {log}"
