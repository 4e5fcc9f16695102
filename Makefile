# The project's two commands: `make demo` and `make test`.
# Both create .venv (Python >= 3.12) and install everything on first use.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# Find a Python >= 3.12: python3.13/python3.12 on PATH, else pyenv's 3.12+/3.13+.
FIND_PYTHON := scripts/find_python.sh

export HF_HUB_DISABLE_TELEMETRY := 1
export WANDB_MODE := disabled

.PHONY: demo test setup clean bench

$(STAMP): pyproject.toml envs/lerobot_env_uav/pyproject.toml policies/lerobot_policy_uav/pyproject.toml
	@PYBIN="$$(bash $(FIND_PYTHON))" || exit 1; \
	echo "Using $$PYBIN ($$($$PYBIN --version))"; \
	test -x $(PY) || $$PYBIN -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]" -e envs/lerobot_env_uav -e policies/lerobot_policy_uav
	@touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/uav-demo

# Two test processes (pytest-xdist): the suite is mostly single-threaded CLIs and rollouts,
# so the second core halves its wall time; TEST_WORKERS=0 runs it in one process.
TEST_WORKERS ?= 2

test: $(STAMP)
	$(PY) -m pytest tests -n $(TEST_WORKERS) --dist worksteal

bench: $(STAMP)
	$(PY) scripts/bench_env.py

clean:
	rm -rf $(VENV) outputs .pytest_cache
