# make demo: create .venv, install ldmsim, run the main job and write its report.
# make test: create .venv if needed, install, lint, type-check and run the tests.
# Both install the exact versions of requirements.lock (make lock refreshes it; make
# test-latest tries the newest releases in .venv-latest, without the lock).
VENV   ?= .venv
PYTHON ?= python3
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.ldmsim-installed
OUT    ?= results
LOCK    = requirements.lock
# what the install is held to: the lock's exact versions (empty in make test-latest)
CONSTRAINTS ?= -c $(LOCK)

.PHONY: demo test test-fast test-latest lint lock bench maps clean

$(STAMP): pyproject.toml $(LOCK)
	@echo "== installing ldmsim and its dependencies into $(VENV) (a minute or two the first time)"
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade $(CONSTRAINTS) pip
	$(BIN)/python -m pip install $(CONSTRAINTS) -e '.[dev]'
	@# the package's bytecode, as pip writes it for an install that is not editable: a
	@# process that may not write it (PYTHONDONTWRITEBYTECODE, as Docker images often set)
	@# would compile the source on each start (0.1 s); a stale file is recompiled in memory
	$(BIN)/python -m compileall -q sim planner controllers
	touch $(STAMP)

# The lock: the newest releases pyproject.toml's ranges admit (runtime and dev), resolved
# by pip in a venv of its own with this machine's index configuration, frozen to exact
# versions. Run it when make test-latest passes on releases newer than the lock's.
lock:
	rm -rf .venv-lock
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet --upgrade pip
	.venv-lock/bin/python -m pip install --quiet -e '.[dev]'
	{ echo "# ldmsim's lock: exact versions of every runtime and dev dependency, for"; \
	  echo "# python $$(.venv-lock/bin/python -c 'import platform; print(platform.python_version(), platform.machine())')."; \
	  echo "# Made by make lock; make demo and make test install with -c requirements.lock."; \
	  .venv-lock/bin/python -m pip freeze --all --exclude ldmsim; } > $(LOCK).new
	mv $(LOCK).new $(LOCK)
	rm -rf .venv-lock
	@echo "$(LOCK): $$(grep -c '==' $(LOCK)) packages"

# The newest releases, without the lock, in a venv of their own: drift shows up here
# before it reaches a fresh clone. Not in .ci/run (it is a question about tomorrow).
test-latest:
	rm -rf .venv-latest
	LDMSIM_UNLOCKED=1 $(MAKE) test VENV=.venv-latest CONSTRAINTS=

demo: $(STAMP)
	@echo "== the map, 15 synthetic drivers, the paper's evaluation"
	$(BIN)/ldmsim map show maps/m62/m62.net.xml -o $(OUT)/m62_map.png
	$(BIN)/ldmsim drivers generate --count 15 --seed 0 -o data/drivers/
	$(BIN)/ldmsim evaluate --drivers data/drivers/ -o $(OUT)/paper/
	@echo "report: $(OUT)/paper/report.html"

lint: $(STAMP)
	@echo "== ruff"
	$(BIN)/ruff check sim planner controllers tests bench examples
	@echo "== mypy (strict)"
	$(BIN)/mypy

test: lint
	@echo "== tests (all, slow end-to-end ones included)"
	$(BIN)/pytest -q sim planner controllers tests examples
	@echo "== CI gates: scenarios/smoke/"
	$(BIN)/ldmsim check scenarios/smoke/

test-fast: $(STAMP)
	LDMSIM_FUZZ=fast $(BIN)/pytest -q -n 2 -m "not slow" sim planner controllers tests examples

bench: $(STAMP)
	$(BIN)/python -m bench.startup -o $(OUT)/bench_startup.json
	$(BIN)/python -m bench.road -o $(OUT)/bench_road.json
	$(BIN)/python -m bench.closed_loop -o $(OUT)/bench_closed_loop.json
	$(BIN)/python -m bench.step_parts -o $(OUT)/bench_step_parts.json
	$(BIN)/python -m bench.planner -o $(OUT)/bench_planner.json
	$(BIN)/python -m bench.sweep -o $(OUT)/bench_sweep.json
	$(BIN)/python -m bench.traffic -o $(OUT)/bench_traffic.json
	$(BIN)/python -m bench.plugins -o $(OUT)/bench_plugins.json
	$(BIN)/python -m bench.rejections -o $(OUT)/bench_rejections.json
	$(BIN)/python -m bench.search -o $(OUT)/bench_search.json
	$(BIN)/python -m bench.exchange -o $(OUT)/bench_exchange.json
	$(BIN)/python -m bench.sbft -o $(OUT)/bench_sbft.json
	$(BIN)/python -m bench.requirements -o $(OUT)/bench_requirements.json
	$(BIN)/python -m bench.falsification -o $(OUT)/bench_falsification.json

maps: $(STAMP)
	$(BIN)/ldmsim map design maps/m62 && $(BIN)/ldmsim map build maps/m62
	$(BIN)/ldmsim map design maps/s_curve && $(BIN)/ldmsim map build maps/s_curve

clean:
	rm -rf $(VENV) .venv-latest .venv-lock $(OUT) data .mypy_cache .pytest_cache .ruff_cache
