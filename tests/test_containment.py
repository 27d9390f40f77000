"""Containment: the workflow, run as a user would on a capture folder elsewhere, never
modifies its input and writes nothing outside results/, logs/ and benchmarks/ (and
Snakemake's own .snakemake/) of its working directory; a capture name that points
elsewhere is refused before anything is written."""

import hashlib
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cagetrack.synth.capture import default_capture

REPO = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow
ALLOWED_TOP = {"results", "logs", "benchmarks", ".snakemake"}
# Not watched in the repository: git's and the venv's own files, and .snakemake/ (ignored;
# a lint run from the repository makes it).
UNWATCHED = {".git", ".venv", "__pycache__", ".snakemake"}


def snakemake(workdir, capture, env=None, prefix=()):
    return subprocess.run([*prefix, sys.executable, "-m", "snakemake", "--cores", "2", "-s",
                           str(REPO / "Snakefile"), "--directory", str(workdir),
                           "--config", f"capture={capture}"],
                          capture_output=True, text=True, env=env, cwd=workdir.parent)


def snapshot(folder):
    """{relative path: (kind, mtime_ns, sha256 or None)} of every file and folder."""
    folder = Path(folder)
    state = {".": ("dir", folder.stat().st_mtime_ns, None)}
    for path in sorted(folder.rglob("*")):
        st = path.lstat()
        if path.is_dir() and not path.is_symlink():
            state[str(path.relative_to(folder))] = ("dir", st.st_mtime_ns, None)
        else:
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            state[str(path.relative_to(folder))] = ("file", st.st_mtime_ns, digest)
    return state


def repo_status():
    """``git status --porcelain --ignored`` of the repository, without __pycache__."""
    proc = subprocess.run(["git", "status", "--porcelain", "--ignored"], cwd=REPO,
                          capture_output=True, text=True, check=True)
    return {line for line in proc.stdout.splitlines() if "__pycache__" not in line}


def files_named(folder, names, since_ns):
    """Files under ``folder`` named one of ``names`` and modified at or after ``since_ns``.

    Other people may edit the repository while the test runs, so a plain before/after
    comparison of the tree could blame the workflow for their files; a stray output of
    the workflow would bear the name of one of its outputs.
    """
    found = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = [d for d in dirnames if d not in UNWATCHED]
        for name in filenames:
            path = Path(dirpath) / name
            if name in names and path.stat().st_mtime_ns >= since_ns:
                found.append(str(path))
    return found


# System calls that create, change or remove a path, and chdir: under strace -y every
# call on AT_FDCWD shows the process's working directory, which resolves relative names.
TRACED = ("open,openat,creat,mkdir,mkdirat,rename,renameat,renameat2,unlink,unlinkat,"
          "rmdir,link,linkat,symlink,symlinkat,truncate,chdir")
WRITE_FLAGS = re.compile(r"O_WRONLY|O_RDWR|O_CREAT|O_TRUNC|O_APPEND")
NAME = r'"((?:[^"\\]|\\.)*)"'
AT_NAME = re.compile(r"(?:AT_FDCWD|\d+)<([^>]*)>, " + NAME)     # (folder fd, name) pairs
STRING = re.compile(NAME)
RESULT = re.compile(r"\) += (-?\d+)(?:<[^>]*>)?(?: .*)?$")
# Which string arguments of the plain (not *at) calls name a path the call changes.
CHANGED = {"open": slice(0, 1), "creat": slice(0, 1), "mkdir": slice(0, 1),
           "unlink": slice(0, 1), "rmdir": slice(0, 1), "truncate": slice(0, 1),
           "rename": slice(0, 2), "link": slice(1, 2), "symlink": slice(1, 2)}


def strace_works():
    """Whether strace is installed and may trace here (ptrace can be forbidden)."""
    return shutil.which("strace") is not None and subprocess.run(
        ["strace", "-f", "--seccomp-bpf", "-qq", "-o", os.devnull, "true"],
        capture_output=True).returncode == 0


def strace_prefix(trace):
    """The strace command that records the file system calls of a run and its children."""
    return ["strace", "-f", "--seccomp-bpf", "-qq", "-y", "-e", f"trace={TRACED}",
            "-e", "signal=none", "-o", str(trace)]


def written_paths(trace):
    """Absolute paths that the traced processes created, wrote, renamed or removed."""
    pending, cwd, paths = {}, {}, set()
    for line in Path(trace).read_text().splitlines():
        pid, _, rest = line.partition(" ")
        rest = rest.lstrip()                        # strace pads short pids with spaces
        if rest.endswith("<unfinished ...>"):
            pending[pid] = rest[: -len("<unfinished ...>")]
            continue
        if rest.startswith("<... "):
            rest = pending.pop(pid, "") + rest.split("resumed>", 1)[1]
        call, _, args = rest.partition("(")
        result = RESULT.search(args)
        if result is None or int(result.group(1)) < 0:
            continue                                # a failed call changed nothing
        pairs = AT_NAME.findall(args)
        if args.startswith("AT_FDCWD<") and pairs:
            cwd[pid] = pairs[0][0]
        if call == "chdir":
            cwd[pid] = os.path.join(cwd.get(pid, "/"), STRING.search(args).group(1))
            continue
        if call.startswith("open") and not WRITE_FLAGS.search(args):
            continue
        if call not in CHANGED:                     # an *at call: names relative to folders
            changed = [os.path.join(folder, name) for folder, name in pairs]
        else:
            changed = STRING.findall(args)[CHANGED[call]]
            for name in changed:
                assert os.path.isabs(name) or pid in cwd, f"no working directory: {line}"
            changed = [os.path.join(cwd.get(pid, "/"), name) for name in changed]
        paths.update(os.path.normpath(p) for p in changed)
    return paths


@pytest.fixture(scope="module")
def contained_run(tmp_path_factory):
    """One run of the workflow with every place it could write watched.

    Layout: ``root/capture`` (the input), ``root/work`` (the --directory),
    ``root/tmp`` (TMPDIR of the run); Snakemake is started from ``root``.
    """
    root = tmp_path_factory.mktemp("contained")
    capture = root / "capture"
    default_capture(capture)
    (root / "tmp").mkdir()
    workdir = root / "work"
    workdir.mkdir()
    before = {"capture": snapshot(capture), "root": sorted(p.name for p in root.iterdir()),
              "repo": repo_status()}
    env = dict(os.environ, TMPDIR=str(root / "tmp"))
    trace = root.parent / f"{root.name}.strace" if strace_works() else None
    start_ns = time.time_ns()
    proc = snakemake(workdir, capture, env=env,
                     prefix=strace_prefix(trace) if trace else [])
    after = {"capture": snapshot(capture), "root": sorted(p.name for p in root.iterdir()),
             "repo": repo_status()}
    return {"root": root, "workdir": workdir, "proc": proc, "before": before,
            "after": after, "start_ns": start_ns, "trace": trace}


def test_run_succeeds(contained_run):
    proc = contained_run["proc"]
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = contained_run["workdir"] / "results" / "synthetic"
    assert (out / "summary.json").is_file() and (out / "report" / "index.html").is_file()


def test_capture_is_never_modified(contained_run):
    before, after = contained_run["before"]["capture"], contained_run["after"]["capture"]
    assert set(after) == set(before), sorted(set(after) ^ set(before))
    changed = [p for p in before if after[p] != before[p]]
    assert not changed, changed


def test_nothing_written_outside_results_logs_benchmarks(contained_run):
    workdir = contained_run["workdir"]
    assert contained_run["proc"].returncode == 0
    assert {p.name for p in workdir.iterdir()} == ALLOWED_TOP
    # Each top folder holds the capture's name only (results/<name>/...).
    for top in ("results", "logs", "benchmarks"):
        assert [p.name for p in (workdir / top).iterdir()] == ["synthetic"], top
    # No sibling of the capture and the workdir appeared; the run's temporary folder was
    # emptied by whatever used it.
    assert contained_run["after"]["root"] == contained_run["before"]["root"]
    assert list((contained_run["root"] / "tmp").iterdir()) == []


def test_repository_tree_unchanged(contained_run):
    workdir = contained_run["workdir"]
    assert contained_run["proc"].returncode == 0
    before, after = contained_run["before"]["repo"], contained_run["after"]["repo"]
    # No results/, logs/ or benchmarks/ (nor anything in them) appeared in the repository.
    changed = {line[3:].split("/")[0] for line in before ^ after}
    assert not changed & ALLOWED_TOP, sorted(before ^ after)
    # No file named as one of the run's outputs was written anywhere in the tree.
    outputs = {p.name for top in ("results", "logs", "benchmarks")
               for p in (workdir / top).rglob("*") if p.is_file()}
    assert len(outputs) > 20
    assert files_named(REPO, outputs, contained_run["start_ns"]) == []


def test_capture_name_outside_results_is_refused(tmp_path):
    capture = tmp_path / "a" / "capture"
    default_capture(capture)
    manifest = capture / "capture.yaml"
    text = manifest.read_text()
    assert "\nname: synthetic\n" in text
    manifest.write_text(text.replace("\nname: synthetic\n", "\nname: ../../outside\n"))
    workdir = tmp_path / "a" / "work"
    workdir.mkdir()
    captured = snapshot(capture)
    proc = snakemake(workdir, capture)
    output = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "Traceback" not in output
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, proc.stderr
    assert re.fullmatch(rf"error: {re.escape(str(manifest))}: at name: .*'\.\./\.\./outside'.*",
                        errors[0]), errors[0]
    # Refused before any job: no results, logs or benchmarks anywhere ../../outside could
    # have led (from results/, logs/ or benchmarks/ of the workdir: tmp_path/a/outside).
    assert {p.name for p in workdir.iterdir()} <= {".snakemake"}
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["capture", "work"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]
    assert snapshot(capture) == captured


def test_every_file_system_change_is_inside_the_run_folders(contained_run):
    """Traced: every path any process of the run created, wrote, renamed or removed."""
    if contained_run["trace"] is None:
        pytest.skip("strace is not installed or may not trace here")
    assert contained_run["proc"].returncode == 0
    workdir, root = contained_run["workdir"], contained_run["root"]
    allowed = [workdir / top for top in ALLOWED_TOP] + [root / "tmp"]
    # Libraries' caches in the user's cache folder (Snakemake's copy of the workflow's
    # sources, font caches) are the user's to clear, not outputs of the run.
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    outside = sorted(p for p in written_paths(contained_run["trace"])
                     if p != str(workdir) and not p.startswith("/dev/")
                     and "__pycache__" not in Path(p).parts
                     and not any(Path(p).is_relative_to(a) for a in [*allowed, cache]))
    assert outside == []
