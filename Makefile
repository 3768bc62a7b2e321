# Two commands matter: `make demo` and `make test`. Both create and use the local
# virtual environment .venv and install what the project needs into it.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench venv clean system-deps node-deps

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# Optional system packages (espeak-ng gives real phoneme durations and audio).
# Everything works without them; this target tries and carries on if it cannot.
system-deps:
	-@command -v espeak-ng >/dev/null 2>&1 || (command -v apt-get >/dev/null 2>&1 && \
	  (apt-get install -y -q espeak-ng >/dev/null 2>&1 || \
	   (apt-get update -q >/dev/null 2>&1 && apt-get install -y -q espeak-ng >/dev/null 2>&1)) || true)

demo: $(STAMP)
	$(BIN)/jtongue demo --out out

# Optional: the Khronos glTF validator (npm package gltf-validator, package.json) that the GLB
# tests run through node; without npm, or offline, those checks are skipped.
node-deps:
	-@test -f node_modules/gltf-validator/package.json || ! command -v npm >/dev/null 2>&1 || \
	  npm ci --silent --no-audit --no-fund || true

test: $(STAMP) node-deps
	$(BIN)/python -m pytest -n 2 -q

lint: $(STAMP)
	$(BIN)/ruff check jtongue fitting data_synthetic tests benchmarks

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) .jax_cache out node_modules
