# The cage around the template, and its interior as tets (harmonic coordinates only).


rule prepare_cage:
    input:
        capture=capture_json(),
        sources=cage_sources,
    output:
        cage=f"{OUT}/cage/cage.obj",
        report=f"{OUT}/cage/cage.json",
    log:
        f"{LOGS}/prepare_cage.log",
    benchmark:
        f"{BENCH}/prepare_cage.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("prepare_cage"),
        runtime=runtime("prepare_cage"),
    params:
        run=stage("prepare_cage"),
        settings=stage_settings("cage"),
    # BLAS on one thread: its matrices here are small, and spinning BLAS threads slowed a
    # QR 100x on a busy machine.
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --settings {params.settings}"
        " --out-cage {output.cage} --out-report {output.report} 2> {log}"


rule tetrahedralize:
    input:
        rules.prepare_cage.output.cage,
    output:
        f"{OUT}/cage/tetmesh.h5",
    log:
        f"{LOGS}/tetrahedralize.log",
    benchmark:
        f"{BENCH}/tetrahedralize.tsv"
    threads: 2
    resources:
        mem_mb=mem_mb("tetrahedralize"),
        runtime=runtime("tetrahedralize"),
    params:
        run=stage("tetrahedralize"),
        settings=stage_settings("tets"),
    shell:
        "{params.run} --cage {input} --settings {params.settings}"
        " --threads {threads} --out {output} 2> {log}"
