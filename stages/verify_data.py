"""Verify a data folder against its entry in data_manifest.yaml (counts and sha256).

    python stages/verify_data.py crane ../shared/data/crane
    python stages/verify_data.py crane ../shared/data/crane --print   # recompute the entry
"""

import argparse
import sys
from pathlib import Path

from cagetrack.cli import run
from cagetrack.errors import InputError
from cagetrack.io import folder_digest, load_manifest, verify

MANIFEST = Path(__file__).resolve().parent.parent / "data_manifest.yaml"


def main(args):
    entries = load_manifest(args.manifest)
    if args.name not in entries:
        raise InputError(args.manifest, f"no dataset named {args.name!r} "
                                        f"(known: {', '.join(entries)})")
    entry = entries[args.name]
    if args.print:
        for group in entry["files"]:
            count, digest = folder_digest(args.folder, group["pattern"])
            print(f"- pattern: {group['pattern']!r}\n  count: {count}\n  sha256: {digest}")
        return
    problems = verify(args.folder, entry)
    for p in problems:
        print(f"{args.folder}: {p}", file=sys.stderr)
    if problems:
        sys.exit(1)
    print(f"{args.folder}: matches {args.name} in {args.manifest.name}")


parser = argparse.ArgumentParser(prog="verify_data", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("name", help="dataset name in the manifest")
parser.add_argument("folder", type=Path)
parser.add_argument("--manifest", type=Path, default=MANIFEST)
parser.add_argument("--print", action="store_true", help="print the folder's counts and digests")

if __name__ == "__main__":
    run(main, parser)
