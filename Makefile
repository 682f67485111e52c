# FlyKites: one entry point.
#   make demo   - full cave mission with tasks in the embedded simulator, writes results/demo/ (no root needed)
#   make test   - sets up everything (ROS 1 from Debian when missing, venv, catkin build) and runs all tests
#   make bench  - benchmarks; refreshes the tables in BENCHMARKS.md
#   make soak   - long fault-injection soak
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
SYS_PY := $(shell test -x /usr/bin/python3 && echo /usr/bin/python3 || command -v python3)
OUT ?= results

.PHONY: demo test bench soak venv ros-setup catkin clean lint compare

$(VENV)/.stamp-venv: pyproject.toml
	@echo "== python environment in $(VENV) (from $(SYS_PY), with system site packages for rospy)"
	@if [ ! -x $(PY) ]; then \
	  $(SYS_PY) -m venv --system-site-packages $(VENV) 2>/dev/null || \
	  { echo "   $(SYS_PY) -m venv failed (no python3-venv?); trying python3 without system packages"; \
	    rm -rf $(VENV); python3 -m venv $(VENV); }; \
	fi
	$(PY) -m pip install -q --upgrade pip >/dev/null 2>&1 || true
	$(PY) -m pip install -q "numpy<2" -e ".[test]"
	@touch $@

venv: $(VENV)/.stamp-venv

demo: venv
	$(PY) -m flykites.cli run --world worlds/cave.world --tasks worlds/cave.tasks.yaml \
	  --method flykites --robots 8 --seed 0 --out $(OUT)/demo
	@echo "report: $(OUT)/demo/report.html"

ros-setup:
	bash scripts/setup_ros.sh --screenshots

catkin: venv
	bash scripts/build_catkin.sh

test: ros-setup venv catkin
	set +u; source devel/setup.bash; set -u; \
	  $(PY) -m pytest -q -ra tests

bench: venv
	$(PY) -m flykites.cli bench --out $(OUT)/bench --update-benchmarks BENCHMARKS.md

compare: venv
	$(PY) -m flykites.cli compare --worlds worlds/cave.world worlds/emporium.world \
	  --methods flykites,sep,op-dm,op-sta,no-dt,full-comm --seeds 5 --workers 2 --out $(OUT)/compare

soak: venv
	$(PY) -m flykites.cli soak --seeds 50 --worlds worlds/cave.world worlds/emporium.world \
	  ../shared/maps/cave_fingers.png --faults random --out $(OUT)/soak

lint: venv
	$(PY) -m pip install -q vermin >/dev/null && $(VENV)/bin/vermin -q -t=3.8- --no-tips --violations src/flykites/src

clean:
	rm -rf build devel install $(OUT) .pytest_cache
