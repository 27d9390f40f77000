# The fit of eq. 3: planned once, then run per chunk of frames, and eq. 2 regenerating
# every frame's mesh.


rule plan_fit:
    input:
        rig=rules.rig.output,
        capture=capture_json(),
        sources=calibration_sources,
        # An explicit constraint list is an input: editing it refits.
        constraints=[config["constraints_file"]] if config["constraints_file"] else [],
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
    shell:
        "OMP_NUM_THREADS=1 {params.run} --rig {input.rig} --capture-json {input.capture}"
        " --constraint-fraction {params.fraction} --constraint-strategy {params.strategy}"
        " {params.constraints} --laplacian-weight {params.weight}"
        " --calibration-frames {params.calibration} {params.rotations} --loss {params.loss}"
        " --huber-threshold {params.huber} --fit-iterations {params.iterations}"
        " --temporal-weight {params.temporal} --seed {params.seed} --out {output} 2> {log}"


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
