# Two entry points for a fresh machine (Python >= 3.10 with venv):
#   make demo   creates .venv, installs drake-occl and runs the main job on the default cell
#   make test   creates .venv, installs drake-occl with its test tools, lints and runs the tests
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= out

$(BIN)/drake-occl: pyproject.toml
	python3 -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

.PHONY: demo test
demo: $(BIN)/drake-occl
	mkdir -p $(OUT)
	$(BIN)/drake-occl detect scenarios/three_arm_cell.yaml \
		--layout scenarios/layouts/manual_4.yaml --map $(OUT)/manual_4_map.png
	@echo "coverage maps: $(OUT)/manual_4_map.png"

test: $(BIN)/drake-occl
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q
