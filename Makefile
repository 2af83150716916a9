# One command per job on a fresh machine (Python >= 3.11 with venv, a C compiler).
#   make paper  - set up, run the paper's pitch experiment on both models, write its report
#   make test   - set up and run the test suite (what CI runs)
VENV ?= .venv
PY := $(VENV)/bin/python
BIN := $(VENV)/bin

.PHONY: setup paper test clean

$(BIN)/finrocket-sim: pyproject.toml setup.py $(wildcard src/plugins/*.c src/plugins/*.h)
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"
	touch $@

setup: $(BIN)/finrocket-sim

paper: setup
	$(BIN)/finrocket-sim analyze --preset paper --out out/analyze
	$(BIN)/finrocket-sim run scenarios/paper_pitch_step.yaml --backend linear,nonlinear \
	    --out out/paper_pitch_step
	$(BIN)/finrocket-sim compare out/paper_pitch_step/linear.csv \
	    out/paper_pitch_step/nonlinear.csv --reference nonlinear --out out/paper_pitch_step/compare
	$(BIN)/finrocket-sim compare --paper --out out/paper_table

test: setup
	$(BIN)/ruff check .
	$(PY) -m pytest

clean:
	rm -rf out build *.egg-info
