"""A non-editable install works without the repository's library: the schemas ship in
the package, and the workflow runs from another directory with the installed cagetrack."""

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def build_options(tmp_path, env):
    """pip's options to build cagetrack here: without isolation when this environment has
    the build backend pyproject.toml asks for (the test extra brings it), else isolated,
    when the package index can give it; skips the test when neither can."""
    from importlib.metadata import PackageNotFoundError, version

    from packaging.requirements import Requirement

    backend = Requirement(re.search(r'^requires = \["([^"]+)"\]$',
                                    (REPO / "pyproject.toml").read_text(), re.M).group(1))
    try:
        if backend.specifier.contains(version(backend.name)):
            return ["--no-build-isolation"]
    except PackageNotFoundError:
        pass
    probe = subprocess.run([sys.executable, "-m", "pip", "download", "--quiet", "--no-deps",
                            "--timeout", "10", "--retries", "0", "--dest",
                            str(tmp_path / "probe"), str(backend)],
                           capture_output=True, text=True, env=env)
    if probe.returncode != 0:
        pytest.skip(f"{backend} is neither installed nor to be had from the package index "
                    f"(offline?): {probe.stderr.strip().splitlines()[-1:]}")
    return []


@pytest.mark.slow
def test_installed_package_runs_the_workflow_elsewhere(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}   # nothing but the venv
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    site = Path(subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()"
                                "['purelib'])"], capture_output=True, text=True,
                               check=True, env=env).stdout.strip())
    # The dependencies come from this test's environment as a plain path entry (its .pth
    # files, the editable cagetrack among them, are not processed); cagetrack itself is
    # installed from a built wheel, not linked.
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    # Built from a copy: setuptools leaves build/ and egg-info beside the sources.
    source = tmp_path / "source"
    shutil.copytree(REPO / "cagetrack", source / "cagetrack",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    # --ignore-installed: else pip uninstalls this environment's cagetrack first.
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--ignore-installed", *build_options(tmp_path, env), "--prefix",
                    str(env_dir), str(source)], check=True, capture_output=True, env=env)
    where = subprocess.run([python, "-c", "import cagetrack, cagetrack.settings as s; "
                            "print(cagetrack.__file__); print(s.SCHEMA_DIR)"],
                           capture_output=True, text=True, check=True, cwd=tmp_path,
                           env=env)
    package, schemas = where.stdout.split()
    assert Path(package).is_relative_to(env_dir), package
    assert (Path(schemas) / "config.schema.yaml").is_file()
    assert not (env_dir / "lib").joinpath("__editable__").exists()

    work = tmp_path / "elsewhere"
    work.mkdir()
    # The stages run with the interpreter that runs Snakemake: the installed cagetrack.
    proc = subprocess.run([python, "-m", "snakemake", "--cores", "2", "-s",
                           str(REPO / "Snakefile"), "--directory", str(work)],
                          capture_output=True, text=True, cwd=work, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((work / "results" / "synthetic" / "summary.json").read_text())
    assert summary["rms_error_pct_diag"] < 1.0
