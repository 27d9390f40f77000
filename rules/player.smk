# The animation player: one self-contained page that regenerates and plays every frame.


rule player:
    input:
        capture=capture_json(),
        sources=player_sources,
        truth=truth_checked,
        animation=rules.export.output.animation,
    output:
        html=f"{OUT}/report/player.html",
        stats=f"{OUT}/report/player.json",
    log:
        f"{LOGS}/player.log",
    benchmark:
        f"{BENCH}/player.tsv"
    # Two pictures read and encoded at once: the camera images are most of its time.
    threads: 2
    resources:
        mem_mb=mem_mb("player"),
        runtime=runtime("player"),
    params:
        run=stage("player"),
        settings=stage_settings("player"),
        truth=lambda wildcards, input: f"--truth {input.truth}" if input.truth else "",
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --animation {input.animation} --settings {params.settings}"
        " --threads {threads} {params.truth}"
        " --out {output.html} --stats {output.stats} 2> {log}"
