# The animation player: one self-contained page that regenerates and plays every frame,
# and its camera pictures, made from the capture alone while the cage is computed.


rule player_pictures:
    input:
        capture=capture_json(),
        sources=picture_sources,
    output:
        f"{OUT}/player/pictures.h5",
    log:
        f"{LOGS}/player_pictures.log",
    benchmark:
        f"{BENCH}/player_pictures.tsv"
    # One thread: the job runs beside the cage, the rig and the fit, one core each.
    threads: 1
    resources:
        mem_mb=mem_mb("player_pictures"),
        runtime=runtime("player_pictures"),
    params:
        run=stage("player_pictures"),
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --threads {threads} --out {output} 2> {log}"


rule player:
    input:
        capture=capture_json(),
        sources=player_sources,
        truth=truth_checked,
        pictures=player_pictures,
        animation=rules.export.output.animation,
    output:
        html=f"{OUT}/report/player.html",
        stats=f"{OUT}/report/player.json",
    log:
        f"{LOGS}/player.log",
    benchmark:
        f"{BENCH}/player.tsv"
    # Two frames' pictures decoded, cropped and encoded at once.
    threads: 2
    resources:
        mem_mb=mem_mb("player"),
        runtime=runtime("player"),
    params:
        run=stage("player"),
        settings=stage_settings("player"),
        truth=lambda wildcards, input: f"--truth {input.truth}" if input.truth else "",
        pictures=lambda wildcards, input: (
            f"--pictures {input.pictures}" if input.pictures else ""
        ),
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --animation {input.animation} --settings {params.settings}"
        " --threads {threads} {params.truth} {params.pictures}"
        " --out {output.html} --stats {output.stats} 2> {log}"
