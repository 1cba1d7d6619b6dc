# Two commands on a fresh machine with Python 3.11+ and make:
#   make serve   start the planning service on the built-in paper-arm (HOST, PORT to change)
#   make test    lint and run the test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
HOST ?= 127.0.0.1
PORT ?= 8000

.PHONY: install test lint demo serve bench bench-ik bench-plan bench-api load-test examples examples-bundle lint-deploy test-deploy clean
DURATION ?= 60

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	$(BIN)/python -c "import hiika; hiika.warm_up()"  # compile the IK kernels once (cached)
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

test: lint
	$(BIN)/python -m pytest

demo: $(STAMP)
	$(BIN)/python -m hiika

serve: $(STAMP)
	$(BIN)/python -m api --host $(HOST) --port $(PORT)

bench: bench-ik bench-plan bench-api

bench-ik: $(STAMP)
	$(BIN)/python benchmarks/bench_ik.py

bench-plan: $(STAMP)
	$(BIN)/python benchmarks/bench_timing.py
	$(BIN)/python benchmarks/bench_plan.py

bench-api: $(STAMP)
	$(BIN)/python benchmarks/bench_api.py

load-test: $(STAMP)
	$(BIN)/python benchmarks/load_test.py --duration $(DURATION)

examples: $(STAMP)
	$(BIN)/python examples/make_examples.py
	$(BIN)/python -m api.examples_bundle

examples-bundle: $(STAMP)
	$(BIN)/python -m api.examples_bundle

lint-deploy: $(STAMP)
	$(BIN)/hadolint docker/Dockerfile
	docker-compose -f docker/compose.yaml config -q

# The deployment for real (tests/deploy/test_stack.py): base images from Debian's packages where no
# registry is reachable (docker/local-images.sh; as root, for debootstrap), the image built from
# docker/Dockerfile, docker/compose.yaml up with podman-compose, checked, torn down.
DEPLOY_CONF := $(CURDIR)/tests/deploy/containers.conf
test-deploy: $(STAMP)
	CONTAINERS_CONF=$${CONTAINERS_CONF:-$(DEPLOY_CONF)} docker/local-images.sh
	PATH=$(CURDIR)/$(BIN):$$PATH CONTAINERS_CONF=$${CONTAINERS_CONF:-$(DEPLOY_CONF)} \
		$(BIN)/python -m pytest tests/deploy/test_stack.py -m deploy

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
