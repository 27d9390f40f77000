# Other meshes in the cage (setting rebind.meshes): their coordinates in the rig and their
# animation in the export's forms.


rule rebind:
    input:
        capture=capture_json(),
        sources=lambda wildcards: capture_files() + [REBIND[wildcards.mesh]],
        rig=rules.rig.output,
        tets=rules.tetrahedralize.output if HARMONIC else [],
        animation=rules.export.output.animation,
    output:
        animation=f"{OUT}/rebind/{{mesh}}/cage_animation.h5",
        usd=f"{OUT}/rebind/{{mesh}}/cage_animation.usd",
        usd_rig=f"{OUT}/rebind/{{mesh}}/cage_rig.usda",
        glb=f"{OUT}/rebind/{{mesh}}/cage_rig.glb",
    log:
        f"{LOGS}/rebind/{{mesh}}.log",
    benchmark:
        f"{BENCH}/rebind/{{mesh}}.tsv"
    threads: 1
    resources:
        mem_mb=mem_mb("rebind"),
        runtime=runtime("rebind"),
    params:
        run=stage("rebind"),
        mesh=lambda wildcards: REBIND[wildcards.mesh],
        # The export's settings: the rebound mesh is exported in the same forms.
        settings=stage_settings("export"),
        tets=lambda wildcards, input: f"--tets {input.tets}" if input.tets else "",
    shell:
        "OMP_NUM_THREADS={threads} {params.run} --capture-json {input.capture}"
        " --rig {input.rig} {params.tets} --animation {input.animation}"
        " --mesh {params.mesh} --settings {params.settings} --out {output.animation}"
        " --usd {output.usd} --usd-rig {output.usd_rig} --glb {output.glb} 2> {log}"
