# Gymnast on a compliant bar: build, test and run the book.  GNU make; see `make help`.
#
# Every target first makes sure the virtual environment .venv exists and matches environment.txt
# (pinned; works offline apart from the package registries).

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

# One BLAS thread per process: every target that computes runs two processes at once (pytest-xdist
# workers, nbval kernels, the book's notebooks, the diagnosis's Jacobian workers, the sweep's), and
# OpenBLAS's own threads on top of them only compete for the same two cores (measured: the unit
# tests took 587 s with two BLAS threads per worker, 433 s with one; CPU time 1133 s -> 825 s).
# Set it in the environment to override; tools/test_cross_cpu.sh runs its native side with the
# machine's default.
OPENBLAS_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS

# pytest-xdist workers (2-core machine); `make test XDIST= NBVAL_XDIST=` runs everything serially.
# nbval needs --dist loadfile: all cells of one notebook must run in the same worker and kernel.
# --maxschedchunk 1: one test at a time to each worker, so the long tests (collected first,
# tests/conftest.py) spread over both workers instead of arriving in one worker's first chunk
XDIST       ?= -n 2 --maxschedchunk 1
NBVAL_XDIST ?= -n 2 --dist loadfile
# notebooks executed at once by `make book`
NB_JOBS ?= 2
# `make chapter`: notebook, papermill parameters ("name value ..."), output folder
NB  ?=
P   ?=
OUT ?= _run

JUPYTER_BOOK := $(VENV)/bin/jupyter-book
SANITIZE     := tools/nbval_sanitize.cfg

.DEFAULT_GOAL := help
.PHONY: help venv .venv test lint compile test-unit test-notebooks test-cross-cpu book notebooks html chapter bench sweep fits kip results diagnoses clean FORCE

help:
	@echo "Targets (each one creates $(VENV) from environment.txt first if needed):"
	@echo "  make book      execute the notebooks of book/_toc.yml in place (papermill) whose notebook, library"
	@echo "                 modules or data changed since their last run (FORCE=1: all of them), then build"
	@echo "                 the HTML with jupyter-book -W; result: book/_build/html/index.html"
	@echo "  make test      layers and lint, unit tests (pytest tests), nbval: every toc notebook must reproduce its outputs"
	@echo "  make test-cross-cpu  the same with another CPU's rounding (OPENBLAS_CORETYPE=Prescott NUMBA_CPU_NAME=generic, 1 BLAS thread)"
	@echo "  make chapter NB=book/01_model.ipynb P=\"model_file /path/to/model.json\" [OUT=_run]"
	@echo "                 run one notebook with papermill parameters; the executed copy goes to OUT/"
	@echo "  make compile   compile the diagnosis's model variants into the code cache (gymbar compile; make test-unit does it first)"
	@echo "  make bench     benchmarks (bench/run_all.py)"
	@echo "  make sweep     the blind sweep of the diagnosis (gymbar sweep)"
	@echo "  make fits      the swing chapter's fits (gymbar fit-swing, ~20 min)"
	@echo "  make kip       the kip chapter's identifications (gymbar kip, ~3 min)"
	@echo "  make results   the measurement chapters' result files data/{inertia,bar,shoulder,torque}/*.json"
	@echo "  make venv      only create/update $(VENV)"
	@echo "  make clean     remove book/_build"
	@echo "Variables: PYTHON=$(PYTHON) (to create the venv), XDIST='$(XDIST)', NBVAL_XDIST='$(NBVAL_XDIST)', NB_JOBS=$(NB_JOBS)"

# --- virtual environment --------------------------------------------------------------------------
# Re-installed when environment.txt or pyproject.toml is newer than the stamp, or when the venv's
# interpreter is missing (then the stamp is forced out of date).
venv .venv: $(STAMP)

$(STAMP): environment.txt pyproject.toml $(if $(wildcard $(PY)),,FORCE)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@# the packages' bytecode compiled afterwards on both cores (pip compiles it file by file: the
	@# install took about 115 s that way, 55 s + 27 s this way; compileall's exit status is ignored,
	@# as pip ignores a file that does not compile)
	$(PY) -m pip install --no-compile -r environment.txt
	-$(PY) -m compileall -q -j 2 "$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" > /dev/null
	$(PY) -m pip install -e . --no-deps --no-build-isolation
	@# build matplotlib's font cache now, not inside the first notebook run (its message would be output)
	$(PY) -c "import matplotlib.font_manager"
	touch $@

FORCE:

# --- tests ----------------------------------------------------------------------------------------
test: lint test-unit test-notebooks

# the package's layers (import-linter, contracts in pyproject.toml) and a small ruff rule set
lint: $(STAMP)
	$(VENV)/bin/lint-imports
	$(VENV)/bin/ruff check src tests bench tools

# the diagnosis's model variants compiled into the code cache first, two at a time: otherwise the
# first tests of both workers compile the same variants at once (measured in a fresh clone with an
# empty cache: the unit tests took 810 s, 634 s with a warm cache)
compile: $(STAMP)
	$(PY) -m gymbar compile --jobs 2

test-unit: $(STAMP) compile
	$(PY) -m pytest tests -q $(XDIST)

# nbval over exactly the notebooks of the toc (not book/_build's copies)
test-notebooks: $(STAMP)
	@nbs="$$($(PY) tools/run_notebooks.py --list)" || exit 1; \
	echo "PYTHONHASHSEED=0 $(PY) -m pytest --nbval -p no:cacheprovider --nbval-current-env --nbval-sanitize-with $(SANITIZE) -q $(NBVAL_XDIST)" $$nbs; \
	PYTHONHASHSEED=0 $(PY) -m pytest --nbval -p no:cacheprovider --nbval-current-env \
	  --nbval-sanitize-with $(SANITIZE) -q $(NBVAL_XDIST) $$nbs

# the book executed with another CPU's rounding, then nbval natively against it; the unit tests with
# that rounding; data/ unchanged (tools/test_cross_cpu.sh; ~15 min). Not part of CI's `make test`.
test-cross-cpu: $(STAMP)
	tools/test_cross_cpu.sh $(PY)

# --- the book -------------------------------------------------------------------------------------
book: html
	@echo "HTML: $(CURDIR)/book/_build/html/index.html"

notebooks: $(STAMP)
	$(PY) tools/run_notebooks.py -j $(NB_JOBS) $(if $(FORCE),--force)

html: notebooks
	$(JUPYTER_BOOK) build book -W -n --keep-going

chapter: $(STAMP)
	@if [ -z "$(NB)" ]; then \
	  echo 'usage: make chapter NB=book/NN_name.ipynb P="name value ..." [OUT=_run]'; exit 2; \
	fi
	$(PY) tools/run_notebooks.py $(NB) -P '$(P)' -o $(OUT)

# --- benchmarks and sweeps --------------------------------------------------------------------------
bench: $(STAMP)
	$(PY) bench/run_all.py

# the blind sweeps of the diagnosis (chapter 7 reads them): the calibration splits first, then the test split
sweep: $(STAMP)
	$(PY) -m gymbar sweep --split calibration --force
	$(PY) -m gymbar sweep --split calibration2 --force
	$(PY) -m gymbar sweep --split test --force

# the diagnosis chapter's committed diagnoses of the book's sessions (book/07_diagnosis.ipynb reads them)
DIAG_SESSIONS := swing_none swing_mystery swing_knee swing_torque_none swing_torque_spine
diagnoses: $(STAMP)
	@for s in $(DIAG_SESSIONS); do \
	  echo "$(PY) -m gymbar diagnose data/sessions/$$s --out data/diagnosis/$$s.json --force"; \
	  $(PY) -m gymbar diagnose data/sessions/$$s --out data/diagnosis/$$s.json --force --quiet || exit 1; \
	done

# the swing chapter's committed fits (book/06_swing.ipynb reads them)
SWING_SESSIONS := swing_torque_none swing_torque_spine
fits: $(STAMP)
	$(PY) -m gymbar fit-swing $(foreach s,$(SWING_SESSIONS),data/sessions/$(s)) \
	  --out $(foreach s,$(SWING_SESSIONS),data/swing/fit_$(s).json) --force

# the measurement chapters' committed results (chapter 6 assembles its model from them): run each
# chapter with result_file set; the executed copies go to _run/, the book's notebooks are left alone
RESULTS := 02_inertia:inertia/segments.json 03_bar:bar/bar.json 04_shoulder:shoulder/shoulder.json \
           05_torque:torque/torque.json
results: $(STAMP)
	@for r in $(RESULTS); do nb=$${r%%:*}; out=$${r#*:}; \
	  echo "$(PY) tools/run_notebooks.py book/$$nb.ipynb -p result_file ../data/$$out -o _run"; \
	  $(PY) tools/run_notebooks.py book/$$nb.ipynb -p result_file ../data/$$out -o _run || exit 1; \
	done

# the kip chapter's committed identifications (book/08_kip.ipynb reads them)
kip: $(STAMP)
	$(PY) -m gymbar kip --study data/kip --out data/kip/identification.json --force

clean:
	rm -rf book/_build
