# Every target creates and uses .venv by itself.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint sample-logs install clean evaluate fuzz

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/python scripts/demo.py

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench.py

lint: $(STAMP)
	$(BIN)/ruff check bgfdi_cli tests benchmarks scripts

# Campaigns of `bgfdi evaluate` (docs/design.md §9), into out/evaluate/: the README's claims on the
# shipped healthy drive (configs/catalogues/scenarios.toml, with gates), the default catalogue
# (every FSM column) on both shipped healthy drives (the cruise and the field drive; 46 of the 58
# columns detected, README), and a vehicle bgfdi has never seen (tests/data/vehicles/other.toml:
# simulated, identified and evaluated through the command line only, on an urban drive).
EV := out/evaluate
UNSEEN := tests/data/vehicles/other.toml
evaluate: $(STAMP)
	mkdir -p $(EV)/unseen
	$(BIN)/bgfdi identify sample_logs/lift_calibration.csv.gz --road sample_logs/road_calibration.csv.gz \
		-o $(EV)/params.toml
	$(BIN)/bgfdi evaluate sample_logs/normal.mcap -p $(EV)/params.toml -o $(EV)/scenarios -j 2 \
		--catalogue configs/catalogues/scenarios.toml --require 'resistance-ramp-rl.delay_max_s<=20' \
		--require 'puncture-rl.delay_max_s<=3' --require 'tdr>=1' --require 'false_alarms==0' \
		--require 'correct_wheel_rate>=1'
	$(BIN)/bgfdi evaluate sample_logs/normal.mcap sample_logs/field_drive.mcap -p $(EV)/params.toml \
		-o $(EV)/default -j 2 --require 'false_alarms==0' --require 'correct_wheel_rate>=1' \
		--require 'columns_detected>=46'
	$(BIN)/bgfdi simulate --config $(UNSEEN) --drive lift --duration 30 --rate 200 --seed 11 -o $(EV)/unseen/lift.csv.gz
	$(BIN)/bgfdi simulate --config $(UNSEEN) --profile calibration --duration 80 --rate 200 --seed 12 \
		-o $(EV)/unseen/road.csv.gz
	$(BIN)/bgfdi simulate --config $(UNSEEN) --profile urban --duration 90 --rate 200 --seed 13 \
		-o $(EV)/unseen/drive.csv.gz
	$(BIN)/bgfdi identify --config $(UNSEEN) $(EV)/unseen/lift.csv.gz --road $(EV)/unseen/road.csv.gz \
		-o $(EV)/unseen/ident.toml
	$(BIN)/bgfdi evaluate --config $(UNSEEN) $(EV)/unseen/drive.csv.gz -p $(EV)/unseen/ident.toml \
		-o $(EV)/unseen/campaign -j 2 --require 'false_alarms==0'

# The field campaign (scripts/field_campaign.py, into out/field/): 20 simulated vehicles (every chain
# parameter ±10 % off the reference) simulated, identified and evaluated on the field drive through the
# command line, healthy and with configs/catalogues/field.toml; then the minimal detectable faults of
# the reference vehicle on a dry and a snowy drive (out/sweep-road/). Both rewrite their README tables.
.PHONY: evaluate-field
evaluate-field: $(STAMP)
	nice -n 5 $(BIN)/python scripts/field_campaign.py -o out/field --readme
	nice -n 5 $(BIN)/python scripts/field_campaign.py --sweeps -o out/sweep-road --readme

# The property tests (marker fuzz) with a long example budget.
fuzz: $(STAMP)
	BGFDI_FUZZ_EXAMPLES=2000 $(BIN)/python -m pytest -q -m fuzz -p no:cacheprovider

sample-logs: $(STAMP)
	$(BIN)/python scripts/make_sample_logs.py

clean:
	rm -rf $(VENV) out .pytest_cache
