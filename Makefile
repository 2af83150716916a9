# One command per job on a fresh machine (Python >= 3.11 with venv, a C compiler).
#   make paper  - set up, run the paper's pitch experiment on both models, write its report
#                 (every output under out/<command>/<name>/, see docs/reliability.md)
#   make test   - set up and run the test suite without the slow tests (what CI runs first)
#   make test-slow - the slow tests alone (CI runs them after make test)
VENV ?= .venv
PY := $(VENV)/bin/python
BIN := $(VENV)/bin

.PHONY: setup paper test test-slow browser clean

$(BIN)/finrocket-sim: pyproject.toml setup.py $(wildcard src/plugins/*.c src/plugins/*.h)
	@echo "setup: creating the virtual environment $(VENV)"
	python3 -m venv $(VENV)
	@echo "setup: updating pip"
	$(PY) -m pip install -q --upgrade pip
	@echo "setup: installing finrocket-sim with mujoco, dm-control, scipy, python-control," \
	    "matplotlib and the test tools, and compiling its C plugin (a few minutes the first time)"
	$(PY) -m pip install -q -e ".[test]"
	@echo "setup: done ($(BIN)/finrocket-sim)"
	touch $@

setup: $(BIN)/finrocket-sim

paper: setup
	@echo "paper: margins, steps and Bode of the paper's linear model -> out/analyze/paper"
	$(BIN)/finrocket-sim analyze --preset paper
	@echo "paper: the pitch experiment on both models -> out/run/paper_pitch_step"
	$(BIN)/finrocket-sim run scenarios/paper_pitch_step.yaml --backend linear,nonlinear
	@echo "paper: Table 1 and Fig. 7, linear against nonlinear -> out/compare/paper_pitch_step"
	$(BIN)/finrocket-sim compare out/run/paper_pitch_step/linear.csv \
	    out/run/paper_pitch_step/nonlinear.csv --reference nonlinear \
	    --out out/compare/paper_pitch_step
	@echo "paper: our models next to the paper's published numbers -> out/compare/paper_table"
	$(BIN)/finrocket-sim compare --paper
	@echo "paper: the pages of every output and their index -> out/index.html"
	$(BIN)/finrocket-sim report out
	@echo "paper: open $(CURDIR)/out/index.html"

# the report pages' browser tests use Debian's chromium: installed here when missing and
# this is root with apt-get (under CI=true a failed install fails; elsewhere the tests skip)
browser:
	@if command -v chromium >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "browser: installing Debian's chromium for the report pages' browser tests"; \
	    { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; } \
	        >/dev/null || [ "$$CI" != true ]; \
	else echo "browser: no chromium and not root: the browser tests will be skipped"; fi

test: setup browser
	$(BIN)/ruff check .
	$(PY) -m pytest -m "not slow"

test-slow: setup browser
	$(PY) -m pytest -m slow

clean:
	rm -rf out build *.egg-info
