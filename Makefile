# make demo: create .venv, install ldmsim, run the main job and write its report.
# make test: create .venv if needed, install, lint, type-check and run the tests.
VENV   ?= .venv
PYTHON ?= python3
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.ldmsim-installed
OUT    ?= results

.PHONY: demo test test-fast lint bench maps clean

$(STAMP): pyproject.toml
	@echo "== installing ldmsim and its dependencies into $(VENV) (a minute or two the first time)"
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install -e '.[dev]'
	touch $(STAMP)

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
	$(BIN)/python -m bench.planner -o $(OUT)/bench_planner.json
	$(BIN)/python -m bench.sweep -o $(OUT)/bench_sweep.json
	$(BIN)/python -m bench.traffic -o $(OUT)/bench_traffic.json
	$(BIN)/python -m bench.plugins -o $(OUT)/bench_plugins.json
	$(BIN)/python -m bench.rejections -o $(OUT)/bench_rejections.json
	$(BIN)/python -m bench.search -o $(OUT)/bench_search.json
	$(BIN)/python -m bench.exchange -o $(OUT)/bench_exchange.json

maps: $(STAMP)
	$(BIN)/ldmsim map design maps/m62 && $(BIN)/ldmsim map build maps/m62
	$(BIN)/ldmsim map design maps/s_curve && $(BIN)/ldmsim map build maps/s_curve

clean:
	rm -rf $(VENV) $(OUT) data .mypy_cache .pytest_cache .ruff_cache
