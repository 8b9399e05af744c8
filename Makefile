# Two commands on a fresh machine: `make demo` and `make test`. Each creates .venv (Python 3.12) and
# installs the package with its test extras when .venv is missing or pyproject.toml changed.
PYTHON ?= python3.12
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= outputs/demo
SCALE ?= default
# pytest-xdist processes for `make test` (auto: one per CPU; 0 runs the tests in this process)
TEST_WORKERS ?= auto

export HF_HUB_OFFLINE := 1
export MUJOCO_GL := egl
export PYTHONUNBUFFERED := 1

.PHONY: demo test bench lint clean

$(STAMP): pyproject.toml
	@$(BIN)/python -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null || \
		{ rm -rf $(VENV) && $(PYTHON) -m venv $(VENV); }
	@echo "installing lerobot_policy_emma and its dependencies into $(VENV) (the first time takes minutes)"
	$(BIN)/python -m pip install --progress-bar off -e '.[test]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m lerobot_emma.scripts.demo --out=$(OUT) --scale=$(SCALE) $(if $(CLEAN),--clean=true)

test: $(STAMP)
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist=worksteal

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) outputs .pytest_cache
