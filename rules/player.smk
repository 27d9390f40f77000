# The animation player: one self-contained page that regenerates and plays every frame.


rule player:
    input:
        capture=rules.check_capture.output,
        animation=rules.export.output.animation,
    output:
        html=f"{OUT}/report/player.html",
        stats=f"{OUT}/report/player.json",
    log:
        f"{LOGS}/player.log",
    benchmark:
        f"{BENCH}/player.tsv"
    params:
        run=stage("player"),
        images="--camera-images" if config["player_images"] else "--no-camera-images",
        weights=config["player_weights"],
    shell:
        "OMP_NUM_THREADS=1 {params.run} --capture-json {input.capture}"
        " --animation {input.animation} {params.images} --weights {params.weights}"
        " --out {output.html} --stats {output.stats} 2> {log}"
