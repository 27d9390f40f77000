# The rig: the coordinates H of the template in the cage.


rule rig:
    input:
        capture=capture_json(),
        # The template; the frame the cage was built around is one of prepare_cage's.
        sources=lambda wildcards: capture_files(template=True),
        cage=rules.prepare_cage.output.cage,
        tets=rules.tetrahedralize.output if HARMONIC else [],
        report=rules.prepare_cage.output.report,
    output:
        f"{OUT}/rig/rig.h5",
    log:
        f"{LOGS}/rig.log",
    benchmark:
        f"{BENCH}/rig.tsv"
    threads: 2
    resources:
        mem_mb=mem_mb("rig"),
        runtime=runtime("rig"),
    params:
        run=stage("rig"),
        settings=stage_settings("rig"),
        tets=lambda wildcards, input: f"--tets {input.tets}" if input.tets else "",
    shell:
        "OMP_NUM_THREADS={threads} {params.run} --capture-json {input.capture}"
        " --cage {input.cage} {params.tets} --cage-report {input.report}"
        " --settings {params.settings} --out {output} 2> {log}"
