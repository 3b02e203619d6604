# Two entry points: `make demo` and `make test`. Both build .venv from scratch when missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test install clean bench

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first: the CPU wheel on local disk; a plain `torch` would pull a multi-GB CUDA build.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[dev,warp]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=egl $(BIN)/dextag demo --out runs/demo

test: $(STAMP)
	$(BIN)/lint-imports && MUJOCO_GL=egl $(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/dextag bench sim --envs 256,1024 --backend cpu

clean:
	rm -rf $(VENV) runs
