# Mirrors CI. Each target sets up its own virtual environment in .venv on first use.
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: compare benchmark demo test test-fast lint docs bench reproduce spin-map torque-curve clean

$(VENV)/.dev: pyproject.toml constraints.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0  # the CPU build on disk; meets the train extra's range
	PYTHONWARNINGS="ignore:Editable installation" \
		$(PY) -m pip install -q -c constraints.txt -e ".[dev,train,sweep,docs,zoo,video]"
	$(VENV)/bin/swm-gym warmup  # compile every kernel into the cache now, not on first use
	touch $@

COMPARE_SUITE ?= quick
COMPARE_POLICIES ?= spin-only,ol,pd,pd-observer,pid-scheduled,pid-scheduled-observer,lqr,pid-kalman,pid-kalman-observer,mpc,mpc-observer,ppo,ppo-orientation
COMPARE_EPISODES ?= 16
COMPARE_OUT ?= out/compare

compare: $(VENV)/.dev         ## the main job: the quick benchmark suite, every policy, a leaderboard
	$(VENV)/bin/swm-gym benchmark --suite $(COMPARE_SUITE) --policies $(COMPARE_POLICIES) \
		--episodes $(COMPARE_EPISODES) --seed 2000000 --out $(COMPARE_OUT)

benchmark: $(VENV)/.dev       ## the standard suite (19 scenarios; long)
	$(VENV)/bin/swm-gym benchmark --suite standard \
		--policies spin-only,ol,pd,pd-observer,pd-tuned,pd-tuned-observer,pid,pid-observer,pid-scheduled,lqr,ppo,ppo-residual,ppo-orientation \
		--episodes 16 --seed 2000000 --out out/benchmark

demo: $(VENV)/.dev            ## the open-loop spin demo (187.5 rpm)
	$(VENV)/bin/swm-gym demo --out out/demo

reproduce: $(VENV)/.dev       ## the paper's tables and figures (out/paper, about 4 min)
	$(VENV)/bin/swm-gym reproduce --out out/paper

TEST_WORKERS ?= 2  # pytest-xdist workers: this machine's two cores (cold numba compiles are serial)

test: $(VENV)/.dev            ## the whole test suite (what CI runs), on TEST_WORKERS processes
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist worksteal --durations=25

test-fast: $(VENV)/.dev       ## everything but the slow physics runs and end-to-end jobs
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist worksteal -m "not slow"

lint: $(VENV)/.dev           ## ruff (lint + format) and mypy on the library
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check . && $(VENV)/bin/mypy

docs: $(VENV)/.dev           ## the docs site in strict mode (a broken link or API reference fails): out/site
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

bench: $(VENV)/.dev
	$(VENV)/bin/swm-gym bench --out out/bench
	$(PY) scripts/bench_physics.py --out out/bench/bench_physics.json

spin-map: $(VENV)/.dev
	$(PY) scripts/spin_map.py --out docs/spin_map.json

torque-curve: $(VENV)/.dev
	$(PY) scripts/compute_torque_curve.py

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
