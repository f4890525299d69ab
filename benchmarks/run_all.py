"""Run every benchmark in this folder, one after the other (figures for the notes).

Arguments are given to every benchmark: ``./dev.sh bench --smoke`` runs each at a tiny size
(what the tests' smoke run does, one benchmark at a time).
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent

if __name__ == "__main__":
    arguments = sys.argv[1:]
    for script in sorted(HERE.glob("*.py")):
        if script.name != Path(__file__).name:
            print(f"== {script.name}", flush=True)
            sys.argv = [str(script), *arguments]
            runpy.run_path(str(script), run_name="__main__")
