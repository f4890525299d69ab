#!/usr/bin/env bash
# Set-up and the two everyday commands of crashfmu. Each creates or refreshes the project's
# virtual environment (.venv) first, so a fresh clone needs nothing but Python 3.11.
#   ./dev.sh demo      the main job: see the whole thing work (writes to ./out)
#   ./dev.sh test      the whole test suite (--fast: only the tests not marked slow)
#   ./dev.sh test-lowest  the fast tier on the lowest dependency versions pyproject allows
#   ./dev.sh bench     the benchmarks (slow; figures for the notes)
#   ./dev.sh sweep S   a pulse study, e.g. ./dev.sh sweep studies/restitution_over_speed.toml
set -euo pipefail
cd "$(dirname "$0")"
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3

venv() {
    if [ ! -x .venv/bin/python ]; then
        "$PYTHON" -m venv .venv
    fi
    # Reinstall only when the declared dependencies changed since the last install.
    stamp=.venv/.crashfmu-installed
    # (and when the version changed: the installed metadata carries it)
    if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ src/crashfmu/model/__init__.py -nt "$stamp" ]; then
        .venv/bin/python -m pip install --quiet --upgrade pip
        .venv/bin/python -m pip install --quiet -e '.[test]'
        touch "$stamp"
    fi
}

# pyisomme, the tests' independent cross-check of the pulse metrics, pins numpy 1.26, which
# crashfmu (numpy 2) cannot share: it gets an environment of its own, for the tests only.
PYISOMME_VERSION=1.1.0
pyisomme_venv() {
    stamp=.venv-pyisomme/.installed-$PYISOMME_VERSION
    # (and when a run interrupted beside another left the stamp but no Python)
    if [ ! -f "$stamp" ] || [ ! -x .venv-pyisomme/bin/python ]; then
        rm -rf .venv-pyisomme
        "$PYTHON" -m venv .venv-pyisomme
        .venv-pyisomme/bin/python -m pip install --quiet "pyisomme==$PYISOMME_VERSION"
        touch "$stamp"
    fi
    export CRASHFMU_PYISOMME="$PWD/.venv-pyisomme/bin/python"
}

case "${1:-}" in
    demo)  venv; shift; exec .venv/bin/crashfmu demo "$@" ;;
    test)  venv; pyisomme_venv; shift
           if [ "${1:-}" = "--fast" ]; then shift; set -- -m "not slow" "$@"; fi
           exec .venv/bin/python -m pytest "$@" ;;
    test-lowest)
           # A venv of its own with every runtime dependency at its lowest allowed version
           # (.ci/lowest-versions.txt); the code-quality test is left out, since ruff and
           # mypy judge the code against the newest stubs, not the oldest runtime.
           stamp=.venv-lowest/.installed
           if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ .ci/lowest-versions.txt -nt "$stamp" ] \
                  || [ src/crashfmu/model/__init__.py -nt "$stamp" ]; then
               rm -rf .venv-lowest
               "$PYTHON" -m venv .venv-lowest
               .venv-lowest/bin/python -m pip install --quiet --upgrade pip
               .venv-lowest/bin/python -m pip install --quiet -c .ci/lowest-versions.txt -e '.[test]'
               touch "$stamp"
           fi
           shift
           exec .venv-lowest/bin/python -m pytest -m "not slow" --deselect tests/test_quality.py "$@" ;;
    bench) venv; shift; exec .venv/bin/python benchmarks/run_all.py "$@" ;;
    sweep) venv; shift; exec .venv/bin/crashfmu sweep "$@" ;;
    *) echo "usage: ./dev.sh demo | test [--fast] | test-lowest | bench | sweep STUDY.toml  [extra arguments]" >&2
       exit 2 ;;
esac
