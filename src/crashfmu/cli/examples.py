"""``crashfmu examples``: the shipped studies and sample pulses, written into a folder."""

from __future__ import annotations

import argparse
from typing import Any

from .common import output_folder

__all__ = ["add_parsers"]


#: What ``crashfmu examples`` writes out: (the sources folder, inside it, where it goes).
_EXAMPLES = (("studies", "", "studies"), ("examples", "pulses", "examples/pulses"))


def _examples(args: argparse.Namespace) -> int:
    """Write the shipped studies and sample pulses into a folder (from the checkout, or
    from their copies inside the installed wheel), so that the docs' commands that
    name them run after a ``pip install``. A file already there is kept, and said."""
    import shutil

    from ..registry import sources_root

    out = output_folder(args.out, "--out")
    written = kept = 0
    for root, inside, target in _EXAMPLES:
        source = sources_root(root) / inside
        for path in sorted(p for p in source.rglob("*") if p.is_file()):
            if "__pycache__" in path.parts:
                continue
            destination = out / target / path.relative_to(source)
            if destination.exists():  # perhaps edited: never overwritten
                kept += 1
                continue
            destination.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, destination)
            written += 1
        print(f"  {target + '/':<17} {out / target}")
    print(f"crashfmu examples: {written} files written into {out}"
          + (f"; {kept} already there, kept as they were" if kept else ""))
    return 0



def add_parsers(sub: Any) -> None:
    """The ``examples`` subcommand."""
    examples = sub.add_parser("examples", help="write the shipped studies (studies/) and "
                                               "sample pulses (examples/pulses/) into a "
                                               "folder, for the commands of the docs")
    examples.add_argument("--out", default=".", metavar="DIR",
                          help="folder to write studies/ and examples/pulses/ into "
                               "(default: the current folder); files already there are "
                               "kept")
    examples.set_defaults(run=_examples)
