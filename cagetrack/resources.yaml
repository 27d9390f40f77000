# What a workflow job asks a scheduler for, from measurements (cagetrack.resources).
# Figures and how they were measured: docs/cluster.md.

# The capture the costs were measured on: crane (a full run's benchmarks/crane/*.tsv),
# 8 cameras of 1600 x 1200.
reference:
  vertices: 10002
  frames: 175
  job_frames: 25        # a chunk; a whole-sequence job has all the frames
  megapixels: 15.36
  cage: 141

# Snakemake itself runs in every cluster job (the executor's job step): its peak RSS.
snakemake_mb: 150
# Memory 1.5x the estimate (and 1.5x more at each retry), time 3x: a job over its memory
# or time is killed, one under it only holds a slot longer.
memory_margin: 1.5
time_margin: 3
min_runtime: 5          # minutes

# Per rule:
#   memory: base_mb, the stage's peak RSS started on nothing (--help: its imports);
#     kb_per_vertex and mb_per_megapixel (of all cameras), the reference's peak RSS over
#     that (or the scale rows of tests/benchmarks/bench_fit.py where the reference is too
#     small to show it: plan_fit); scales_with, sizes this growth is proportional to.
#   time: seconds of one reference job; scales_with, the sizes it is proportional to
#     ("a|b": the larger ratio of the two).
# A job's frames (job_frames) are compared with the reference's job of the same kind: 25
# frames for a chunk, 175 for the whole sequence.
rules:
  prepare_cage:
    memory: {base_mb: 148, kb_per_vertex: 16.1, mb_per_megapixel: 0, scales_with: []}
    time: {seconds: 7.8, scales_with: [vertices]}
  tetrahedralize:        # the tets grow with the cage and tets.edge_length
    memory: {base_mb: 160, kb_per_vertex: 0, mb_per_megapixel: 0, scales_with: []}
    time: {seconds: 4.5, scales_with: []}
  rig:
    memory: {base_mb: 137, kb_per_vertex: 8.5, mb_per_megapixel: 0, scales_with: [cage]}
    time: {seconds: 1.1, scales_with: [vertices, cage]}
  plan_fit:
    memory: {base_mb: 138, kb_per_vertex: 1.1, mb_per_megapixel: 0, scales_with: []}
    time: {seconds: 0.9, scales_with: [vertices]}
  accuracy_curve:        # 7 plans (the time) and the fit of its frames at each; memory from
    # the 50-frame job (report.accuracy_frames' default) as a share of 175: 395 MB at 175
    memory: {base_mb: 95, kb_per_vertex: 65, mb_per_megapixel: 0, scales_with: [job_frames]}
    time: {seconds: 19, scales_with: [vertices]}
  fit:
    memory: {base_mb: 85, kb_per_vertex: 1.1, mb_per_megapixel: 0, scales_with: [job_frames]}
    time: {seconds: 1.3, scales_with: [vertices, job_frames]}
  regenerate:
    memory: {base_mb: 133, kb_per_vertex: 2.1, mb_per_megapixel: 0, scales_with: [job_frames]}
    time: {seconds: 1.2, scales_with: [vertices, job_frames]}
  score:                 # the 3-D errors are vectorized over the chunk's frames and faces
    memory: {base_mb: 161, kb_per_vertex: 11.1, mb_per_megapixel: 2.1, scales_with: [job_frames]}
    time: {seconds: 5.4, scales_with: [job_frames, megapixels|vertices]}
  export:                # with the rig files: 1.35 times the time without (paired runs)
    memory: {base_mb: 213, kb_per_vertex: 9.8, mb_per_megapixel: 0, scales_with: []}
    time: {seconds: 1.6, scales_with: [frames|vertices]}
  rebind:                # per the rebound mesh's vertices: crane's template subdivided once
    memory: {base_mb: 213, kb_per_vertex: 10.0, mb_per_megapixel: 0, scales_with: []}
    time: {seconds: 6.2, scales_with: [frames|vertices]}
  report:
    memory: {base_mb: 213, kb_per_vertex: 0, mb_per_megapixel: 6.6, scales_with: []}
    time: {seconds: 2.1, scales_with: [frames|megapixels]}
  player_pictures:       # every image decoded once, downscaled, stored as PNG: crane_perf
    # (3.84 Mpx) 142 MB, 25 s at load 6 (17.6 s CPU); the reference's 4x pixels decode 4x
    memory: {base_mb: 118, kb_per_vertex: 0, mb_per_megapixel: 6, scales_with: []}
    time: {seconds: 60, scales_with: [frames, megapixels]}
  player:                # the truth meshes, a block of frames at a time, and crops of the
    # pictures (as shown): crane_perf 151 MB, 25-31 s at load 6, the same at any length
    memory: {base_mb: 89, kb_per_vertex: 6.2, mb_per_megapixel: 0, scales_with: []}
    time: {seconds: 30, scales_with: [frames, megapixels|vertices]}
  track:                 # from tests/benchmarks/bench_track.py, not through a SLURM job
    memory: {base_mb: 150, kb_per_vertex: 20, mb_per_megapixel: 0, scales_with: []}
    time: {seconds: 2.3, scales_with: [job_frames]}
