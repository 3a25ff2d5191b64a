# The two commands of the README:  make demo  |  make test
# Both build .venv from nothing (Debian packages + pip), then run.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Debian packages the project needs at run time (headless EGL/GL for uavloc.render).
APT_PACKAGES ?= libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1
# Demo knobs: minutes of CPU training are set by the epoch count.
DEMO_EPOCHS ?= 4
DEMO_SEGMAP_EPOCHS ?= 12
DEMO_RUN    ?= demo
DEMO_LOGS   ?= logs

.PHONY: venv system-deps demo demo-segmap test test-slow lint format clean

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory system-deps
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[train,dev]"
	# TrackEval (HOTA) without its declared deps: they pull the GUI opencv-python over the headless one.
	$(PY) -m pip install --quiet --no-deps trackeval
	touch $(STAMP)

venv: $(STAMP)

system-deps:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	fi

# Main job on built-in synthetic data (issue 5): generate a small world, train PiLoT on CPU, export
# it to ONNX, and fly the runtime over the held-out region's flights: the table, per-frame CSVs,
# trajectories and Fig. 11-style plots land in $(DEMO_LOGS)/localize/$(DEMO_RUN)/.
demo: venv
	$(PY) -m train experiment=pilot_demo run_name=$(DEMO_RUN) overwrite=true trainer.max_epochs=$(DEMO_EPOCHS) paths.log_dir=$(abspath $(DEMO_LOGS))
	$(PY) -m export experiment=pilot_demo run_name=$(DEMO_RUN) ckpt_path=best paths.log_dir=$(abspath $(DEMO_LOGS))
	$(PY) -m uavloc info $(DEMO_LOGS)/export/$(DEMO_RUN)/$(DEMO_RUN).onnx
	$(PY) -m uavloc evaluate --model $(DEMO_LOGS)/export/$(DEMO_RUN)/$(DEMO_RUN).onnx --root data/synth/world_demo_seed0 --match iowa_grid --out $(DEMO_LOGS)/localize/$(DEMO_RUN)

# The SegMap descriptor end to end (the former main job): train, evaluate against the eigenvalue
# baseline, export, run the runtime, print the benchmark tables.
demo-segmap: venv
	$(PY) -m train experiment=segmap_synth run_name=segmap_$(DEMO_RUN) overwrite=true trainer.max_epochs=$(DEMO_SEGMAP_EPOCHS) paths.log_dir=$(abspath $(DEMO_LOGS))
	$(PY) -m train.eval experiment=segmap_synth run_name=segmap_$(DEMO_RUN) ckpt_path=best paths.log_dir=$(abspath $(DEMO_LOGS))
	$(PY) -m export experiment=segmap_synth run_name=segmap_$(DEMO_RUN) ckpt_path=best paths.log_dir=$(abspath $(DEMO_LOGS))
	$(PY) -m uavloc info $(DEMO_LOGS)/export/segmap_$(DEMO_RUN)/segmap_$(DEMO_RUN).onnx
	$(PY) benchmarks/segmap_quality.py --model $(DEMO_LOGS)/export/segmap_$(DEMO_RUN)/segmap_$(DEMO_RUN).onnx
	$(PY) benchmarks/segmap_runtime_throughput.py --model $(DEMO_LOGS)/export/segmap_$(DEMO_RUN)/segmap_$(DEMO_RUN).onnx
	$(PY) benchmarks/segmap_train_throughput.py --steps 10

test: venv
	$(PY) -m pytest -q -m "not slow"

test-slow: venv
	$(PY) -m pytest -q -m slow

lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: venv
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
