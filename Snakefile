# cagetrack: cage-based tracking of performance animation (Savoye & Franco 2010).
#
#   snakemake --cores 2                          # the embedded synthetic capture
#   snakemake --cores 2 --config capture=PATH    # any capture folder
#
# Stages exchange files under results/<capture>/; logs go to logs/<capture>/ and
# benchmarks to benchmarks/<capture>/. Per-frame stages run in chunks of frames.

from pathlib import Path

from snakemake.utils import min_version

min_version("8.0")


configfile: Path(workflow.basedir) / "config" / "config.yaml"


include: "rules/common.smk"


wildcard_constraints:
    chunk=r"\d+-\d+",
    mesh=r"[\w.-]+",


rule all:
    input:
        f"{OUT}/summary.json",
        f"{OUT}/report/index.html",
        f"{OUT}/report/player.html",
        # The check's own output: after a failed check (which removes it), Snakemake
        # would not redo a missing file that only feeds up-to-date results, and a rerun
        # would pass over the broken capture with "Nothing to be done".
        f"{OUT}/capture.json",
        # The meshes of the rebind.meshes setting, driven by the same cage.
        expand(f"{OUT}/rebind/{{mesh}}/cage_rig.glb", mesh=REBIND),


include: "rules/capture.smk"
include: "rules/cage.smk"
include: "rules/rig.smk"
include: "rules/fit.smk"
include: "rules/track.smk"
include: "rules/score.smk"
include: "rules/report.smk"
include: "rules/player.smk"
include: "rules/rebind.smk"
