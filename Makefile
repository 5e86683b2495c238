# Two entry points for a fresh machine: `make demo` and `make test` (see README).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PACKAGES := src/hawt_common src/hawt_bag src/hawt_plant_sim src/hawt_controller src/hawt_fdi_common src/hawt_fdi_kf src/hawt_fdi_imm src/hawt_analysis src/hawt_scada src/hawt_bringup

.PHONY: install demo test check fuzz lint bench clean

$(STAMP): requirements.txt constraints.txt $(wildcard src/*/setup.py src/*/setup.cfg)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check -r requirements.txt -c constraints.txt
	$(BIN)/python -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation $(addprefix -e ,$(PACKAGES))
	$(BIN)/python -m hawt_analysis.warmup
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/hawt demo

test: $(STAMP)
	$(BIN)/ruff check src test
	$(BIN)/python -m pytest -q test

check: $(STAMP)
	$(BIN)/ruff check src test
	$(BIN)/python -m pytest -q -m "not slow" test

fuzz: $(STAMP)
	HYPOTHESIS_PROFILE=fuzz $(BIN)/python -m pytest -q -m fuzz --hypothesis-show-statistics test

lint: $(STAMP)
	$(BIN)/ruff check src test

bench: $(STAMP)
	$(BIN)/hawt bench all

clean:
	rm -rf $(VENV) ros2_ws/build ros2_ws/install ros2_ws/log
