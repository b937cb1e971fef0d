#!/usr/bin/env bash
# `make test-cross-cpu`: does the book reproduce on a machine whose CPU rounds differently?
#
# A reader's machine is never the one that stored the book's outputs: OpenBLAS picks its kernels by
# processor and numba compiles for the host, so the last bits of every number differ.  This script
# gives another machine's rounding on this one (OPENBLAS_CORETYPE=Prescott NUMBA_CPU_NAME=generic,
# with empty model and numba caches, and one BLAS thread where this machine has two: a threaded
# product sums in another order; the native side runs with OpenBLAS's default thread count, not the
# Makefile's one thread) and checks, in a copy of the working tree:
#   1. every chapter executes that way (tools/run_notebooks.py), then nbval re-runs it natively and
#      compares with those outputs;
#   2. the unit tests pass that way (they compare regenerated data with the committed data);
#   3. nothing under data/ changed.
# Usage: tools/test_cross_cpu.sh PYTHON   (the venv's python; `make test-cross-cpu` passes it)
set -euo pipefail
PY_ARG="${1:-.venv/bin/python}"
PY="$(cd "$(dirname "$PY_ARG")" && pwd)/$(basename "$PY_ARG")"   # absolute, not resolved: the venv is the link
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
WORK=$(mktemp -d "${TMPDIR:-/tmp}/gymbar-cross-cpu.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
COPY="$WORK/repo"
mkdir -p "$COPY"
# the working tree as it is (tracked and new files, not the ignored ones: no .venv, no _build)
(cd "$REPO" && git ls-files -z --cached --others --exclude-standard | xargs -0 -I{} sh -c 'test -e "{}" && printf "%s\0" "{}"' \
  | tar --null -cf - -T -) | tar -xf - -C "$COPY"
cp -r "$COPY/data" "$WORK/data.before"

generic=(env OPENBLAS_CORETYPE=Prescott NUMBA_CPU_NAME=generic OPENBLAS_NUM_THREADS=1 PYTHONPATH="$COPY/src"
         GYMBAR_CACHE_DIR="$WORK/cache-generic" NUMBA_CACHE_DIR="$WORK/numba-generic")
native=(env -u OPENBLAS_NUM_THREADS PYTHONPATH="$COPY/src" GYMBAR_CACHE_DIR="$WORK/cache-native" NUMBA_CACHE_DIR="$WORK/numba-native")
cd "$COPY"

echo "== 1/3 the book executed with another CPU's rounding (OPENBLAS_CORETYPE=Prescott NUMBA_CPU_NAME=generic OPENBLAS_NUM_THREADS=1)"
"${generic[@]}" "$PY" tools/run_notebooks.py -j 2
mapfile -t NBS < <("$PY" tools/run_notebooks.py --list)
echo "== nbval, natively, against those outputs"
PYTHONHASHSEED=0 "${native[@]}" "$PY" -m pytest --nbval -p no:cacheprovider --nbval-current-env \
  --nbval-sanitize-with tools/nbval_sanitize.cfg -q -n 2 --dist loadfile "${NBS[@]}"

echo "== 2/3 the unit tests with another CPU's rounding"
"${generic[@]}" "$PY" -m pytest tests -q -p no:cacheprovider -n 2

echo "== 3/3 data/ unchanged"
diff -r "$WORK/data.before" "$COPY/data"
echo "test-cross-cpu: passed"
