# labkit — the two commands a newcomer needs are `make lab` and `make test`.
# Both build .venv from environment.txt on first use (and again whenever
# environment.txt or pyproject.toml change).

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.labkit-installed
# Small matrices: a multithreaded BLAS only adds overhead (see benchmarks/).
export OMP_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg
# Python caches compiled modules (and pytest its rewritten tests) even where the machine's
# environment says not to: without the cache every kernel, worker, grader and rig process
# compiles labkit again (make test: several seconds of CPU per process on a fresh clone).
unexport PYTHONDONTWRITEBYTECODE
# The EMPS benchmark copy kept beside the project for tests (absent elsewhere: skipped).
export LABKIT_EMPS ?= $(wildcard $(CURDIR)/../shared/datasets/emps)

NBVAL := --nbval-lax --nbval-current-env --nbval-sanitize-with tests/nbval_sanitize.cfg

.PHONY: lab hub test test-all test-long test-load test-sources test-arm64 unit notebooks bench lint clean report demo

$(STAMP): environment.txt pyproject.toml
	@test -n "$(PYTHON)" || { echo "make: Python 3.11 is needed (python3.11 or python3 on PATH)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r environment.txt
	@# (setuptools' editable build warns that a folder named labkit may shadow the package:
	@# that folder is the package itself here)
	PYTHONWARNINGS=ignore $(BIN)/python -m pip install --quiet --no-deps -e .
	$(BIN)/python -m compileall -q labkit tests tools
	@touch $@

# Every Jupyter server this environment starts (make lab, the hub's single-user servers)
# encrypts its kernels' channels (CurveZMQ, which ipykernel's kernelspec offers): otherwise
# each kernel start prints "running over TCP without encryption … susceptible to
# eavesdropping" in the student's terminal. Voilà takes the same setting on its command line.
JUPYTER_CONFIG := $(VENV)/etc/jupyter/jupyter_server_config.json
$(JUPYTER_CONFIG): deploy/jupyter/jupyter_server_config.json $(STAMP)
	@mkdir -p $(dir $@)
	cp $< $@
SETUP := $(STAMP) $(JUPYTER_CONFIG)

# JupyterLab refuses to run as root unless told; containers and lab PCs often are root.
ROOT_FLAG := $(if $(filter 0,$(shell id -u)),--allow-root)

lab: $(SETUP)  ## open JupyterLab on the notebooks (recorded data by default)
	MPLBACKEND=module://matplotlib_inline.backend_inline $(BIN)/jupyter lab $(ROOT_FLAG) notebooks/

# nbval checks the stored outputs, which are those of SOURCE = "recorded": a LABKIT_SOURCE set
# for the lab (a rig, a folder) is cleared here; make test-sources runs the other sources.
# Test files run side by side (pytest-xdist; a notebook's cells, and a file's shared fixtures,
# stay in one process), nbval's kernels forked from a warm process (tests/forked_kernels.py).
# The long runs are in make test-all.
# One worker more than the cores: with one per core the two cores here were 70 % busy (the
# rig's boards and the sandboxes' limits wait on real time); with one more, 97 %.
JOBS ?= $(shell n=$$(nproc 2>/dev/null || echo 1); echo $$((n + 1)))
PARALLEL := -n $(JOBS) --dist loadfile --no-loadscope-reorder
test: $(SETUP)  ## the unit tests and nbval over every notebook, in parallel (make test-all: the rest)
	LABKIT_SOURCE= $(BIN)/python -m pytest tests notebooks exercises solutions $(NBVAL) --fork-kernels $(PARALLEL) -m "not load and not sources and not long"

# Everything make test leaves out: the 60 s rig soak, the real-browser tests and the wheels for
# the students' platforms (test-long), the loaded-machine pass, the notebooks on other sources
# and on ARM64. CI runs it after make test.
test-all: test-long test-load test-sources test-arm64  ## what make test leaves out (CI runs both)
test-long: $(SETUP)  ## the 60 s rig soak, the notebooks and demos in headless Chromium, the wheels
	LABKIT_SOURCE= $(BIN)/python -m pytest tests -m long $(PARALLEL)

# The rig, notebook 09 and grading on a loaded machine: 2 busy processes per core the whole
# time (conftest.py --busy), and the tests marked `load` (notebook 09's step ten times, two
# hanging submissions beside an honest one).
LOADED := tests/test_rig.py tests/test_rig_safety.py tests/test_firmware_in_the_loop.py \
          tests/test_grading.py tests/test_grading_hostile.py notebooks/09_lab_session.ipynb
test-load: $(SETUP)  ## the rig, notebook 09 and grading tests with every core busy
	LABKIT_SOURCE= $(BIN)/python -m pytest --busy 2 $(LOADED) $(NBVAL)

# Every notebook once more with LABKIT_SOURCE=virtual (its experiments on the virtual rig, in
# real time), and notebook 02 on a folder recorded by `labkit rig record`: every cell runs and
# every conclusion the notebooks assert holds (outputs differ from the stored ones).
test-sources: $(SETUP)  ## the notebooks on the virtual rig and on a folder of recordings
	$(BIN)/python -m pytest tests/test_notebooks_sources.py -m sources

# The notebooks' checked outputs and every reference solution graded, under Debian's arm64
# Python run by qemu-user (tools/arm64.sh: a root file system built once in
# /var/cache/labkit-arm64, then reused; .venv's pip downloads the aarch64 wheels). Needs root;
# LABKIT_SKIP_ARM64=1 skips it, saying so.
test-arm64: $(STAMP)  ## the checked notebooks and the reference solutions on ARM64 (qemu-user, as root)
	LABKIT_HOST_PYTHON=$(CURDIR)/$(BIN)/python bash tools/arm64.sh

unit: $(SETUP)
	$(BIN)/python -m pytest tests -m "not load and not sources"

notebooks: $(SETUP)
	LABKIT_SOURCE= $(BIN)/python -m pytest notebooks exercises solutions $(NBVAL)

bench: $(SETUP)  ## speed against python-control, scipy and peers, as ratios
	$(BIN)/python -m pip install --quiet --no-deps -r benchmarks/peers.txt
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

demo: $(SETUP)  ## the lecture demos as code-free pages on http://127.0.0.1:8866 (Voilà)
	$(BIN)/labkit demo --out demos

# A trial JupyterHub from deploy/jupyterhub's config: any name and password, each student's
# server a process of yours (the class setup: deploy/jupyterhub/README.md).
HUB_PROXY := deploy/jupyterhub/node_modules/.bin/configurable-http-proxy
$(HUB_PROXY): deploy/jupyterhub/package-lock.json
	npm ci --prefix deploy/jupyterhub --no-audit --no-fund
hub: $(SETUP) $(HUB_PROXY)  ## a trial JupyterHub on http://127.0.0.1:8000 (deploy/jupyterhub)
	mkdir -p .hub && cd .hub && LABKIT_HUB_AUTH=dummy LABKIT_HUB_SPAWNER=simple \
	  LABKIT_HUB_URL=http://127.0.0.1:8000 LABKIT_HUB_STATE=$(CURDIR)/.hub \
	  $(CURDIR)/$(BIN)/jupyterhub -f $(CURDIR)/deploy/jupyterhub/jupyterhub_config.py

report: $(SETUP)  ## regenerate every figure and table of the lab report into reports/
	$(BIN)/labkit report --out reports

lint: $(SETUP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .pytest_cache
