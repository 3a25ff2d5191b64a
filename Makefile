# The two commands of the README:  make demo  |  make test
# Both build .venv from nothing (Debian packages + pip), then run.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Debian packages the project needs at run time (headless EGL/GL for uavloc.render).
APT_PACKAGES ?= libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1
# Demo knobs: minutes of CPU training are set by the epoch count.
DEMO_EPOCHS ?= 12
DEMO_RUN    ?= demo
DEMO_LOGS   ?= logs

.PHONY: venv system-deps demo test test-slow lint format clean

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory system-deps
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[train,dev]"
	touch $(STAMP)

venv: $(STAMP)

system-deps:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	fi

# Main job on built-in synthetic data: generate segments, train the SegMap descriptor on CPU,
# evaluate on unseen segments against the eigenvalue baseline, export to ONNX, run the runtime,
# and print the benchmark tables.
demo: venv
	$(PY) -m train experiment=segmap_synth run_name=$(DEMO_RUN) overwrite=true trainer.max_epochs=$(DEMO_EPOCHS) paths.log_dir=$(abspath $(DEMO_LOGS))
	$(PY) -m train.eval experiment=segmap_synth run_name=$(DEMO_RUN) ckpt_path=best paths.log_dir=$(abspath $(DEMO_LOGS))
	$(PY) -m export experiment=segmap_synth run_name=$(DEMO_RUN) ckpt_path=best paths.log_dir=$(abspath $(DEMO_LOGS))
	$(PY) -m uavloc info $(DEMO_LOGS)/export/$(DEMO_RUN)/$(DEMO_RUN).onnx
	$(PY) benchmarks/segmap_quality.py --model $(DEMO_LOGS)/export/$(DEMO_RUN)/$(DEMO_RUN).onnx
	$(PY) benchmarks/segmap_runtime_throughput.py --model $(DEMO_LOGS)/export/$(DEMO_RUN)/$(DEMO_RUN).onnx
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
