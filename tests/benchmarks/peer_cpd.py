"""The peer of bench_track.py: non-rigid CPD (probreg), frame to frame. Runs in its own
venv (python -m venv /work/venvs/peer; /work/venvs/peer/bin/pip install probreg==0.3.8),
never in the project's:

    /work/venvs/peer/bin/python tests/benchmarks/peer_cpd.py IN.npz OUT.npz

IN.npz holds ``template`` (m, 3), ``tracked`` (k,) vertex indices fitted, ``clouds``
(F, p, 3) the frames' point clouds (frame 0 included, unused: the template is frame
0), ``beta``, ``lmd``, ``maxiter``, ``tol``. Each frame registers the previous frame's
tracked vertices to the cloud; probreg's transform moves only the fitted points, so the
whole mesh is carried with the same kernel (x + G(x, source) W). OUT.npz: ``meshes``
(F, m, 3) and ``seconds`` (F,), registration and carrying per frame (frame 0: 0).
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from probreg import cpd  # noqa: E402
from probreg import math_utils as mu  # noqa: E402


def main(src: str, dst: str) -> None:
    data = np.load(src)
    mesh = data["template"].astype(np.float64)
    tracked = data["tracked"]
    beta, lmd = float(data["beta"]), float(data["lmd"])
    maxiter, tol = int(data["maxiter"]), float(data["tol"])
    meshes, seconds = [mesh.copy()], [0.0]
    for cloud in data["clouds"][1:]:
        start = time.perf_counter()
        source = mesh[tracked]
        result = cpd.registration_cpd(source, cloud, tf_type_name="nonrigid", maxiter=maxiter,
                                      tol=tol, beta=beta, lmd=lmd)
        w = np.asarray(result.transformation.w)
        mesh = mesh + mu.rbf_kernel(mesh, source, beta) @ w
        seconds.append(time.perf_counter() - start)
        meshes.append(mesh.copy())
        print(f"frame {len(meshes) - 1}: {seconds[-1]:.2f} s", file=sys.stderr, flush=True)
    np.savez(dst, meshes=np.stack(meshes), seconds=np.array(seconds))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
