"""``crashfmu fetch nhtsa NUMBER``: a crash test downloaded by its number into the cache,
for ``nhtsa:NUMBER`` wherever a pulse file is asked for."""

from __future__ import annotations

import argparse
import shutil
from typing import Any

from ..errors import require_extra
from .common import output_folder

__all__ = ["add_parsers"]


def _fetch(args: argparse.Namespace) -> int:
    require_extra("fetch", "crashfmu fetch")
    from ..pulse.fetch import fetch_nhtsa_test, nhtsa_test_number
    from ..pulse.readers import describe_nhtsa_test

    number = nhtsa_test_number(args.test)
    folder = output_folder(args.to, "--to") if args.to else None
    fetched = fetch_nhtsa_test(number, base_url=args.base_url)
    size = fetched.path.stat().st_size
    shown_size = f"{size / 1e6:.1f} MB" if size >= 1e6 else f"{size / 1e3:.0f} kB"
    if fetched.downloaded:
        print(f"crashfmu fetch: NHTSA test {number}, downloaded from {fetched.url} "
              f"({shown_size})")
    else:
        print(f"crashfmu fetch: NHTSA test {number}, in the cache already ({shown_size}; "
              f"delete it to download it again)")
    print(f"  cached   {fetched.path}")
    shown = fetched.path
    if folder is not None:
        shown = folder / fetched.path.name
        shutil.copyfile(fetched.path, shown)
        print(f"  copied   {shown}")
    print(f"  test     {describe_nhtsa_test(fetched.path)}")
    print(f"  read it  crashfmu metrics nhtsa:{number} --cfc 60   (or name {shown})")
    return 0


def add_parsers(sub: Any) -> None:
    """The ``fetch`` subcommand."""
    fetch = sub.add_parser("fetch", help="download a crash test by its number (NHTSA) into "
                                         "the cache, for nhtsa:NUMBER")
    fetch.add_argument("database", choices=("nhtsa",),
                       help="the database: nhtsa (NHTSA's Vehicle Crash Test Database)")
    fetch.add_argument("test", metavar="NUMBER", help="the test's number, e.g. 10146")
    fetch.add_argument("--to", default=None, metavar="DIR",
                       help="also copy the archive (vNNNNN.zip) into DIR (default: only "
                            "the cache)")
    fetch.add_argument("--base-url", default=None, metavar="URL",
                       help="download from this base address instead of NHTSA's (default: "
                            "$CRASHFMU_NHTSA_URL, else NHTSA's)")
    fetch.set_defaults(run=_fetch)
