# Two commands on a fresh machine with Python 3.11+ and make:
#   make serve   start the planning service on the built-in paper-arm (HOST, PORT to change)
#   make test    lint and run the test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
HOST ?= 127.0.0.1
PORT ?= 8000

.PHONY: install lock test lint demo serve bench bench-ik bench-portable bench-plan bench-api load-test examples examples-bundle lint-deploy test-deploy clean
DURATION ?= 60

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# Exact versions with hashes (requirements/*.lock, made by `make lock`): the runtime's (the
# image installs it), the runtime's and the tools' (dev), and the project's own build backend.
# They are resolved for the image's Python, 3.11 on linux x86_64.
$(STAMP): requirements/dev.lock requirements/build.lock pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q --require-hashes -r requirements/build.lock
	$(BIN)/python -m pip install -q --require-hashes -r requirements/dev.lock
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e .
	$(BIN)/python -c "import hiika; hiika.warm_up()"  # compile the IK kernels once (cached)
	touch $(STAMP)

install: $(STAMP)

# Resolve pyproject.toml's ranges again to the newest versions and write the locks; the dev
# lock keeps the runtime lock's versions, the build lock the dev lock's.
UV_COMPILE = $(BIN)/uv pip compile --quiet --upgrade --generate-hashes --python-version 3.11 \
	--python-platform x86_64-manylinux_2_28 --custom-compile-command "make lock"
lock: $(STAMP)
	$(UV_COMPILE) pyproject.toml -o requirements/runtime.lock
	$(UV_COMPILE) pyproject.toml --extra dev -c requirements/runtime.lock -o requirements/dev.lock
	$(BIN)/python -c "import tomllib; print(*tomllib.load(open('pyproject.toml', 'rb'))['build-system']['requires'], sep='\n')" \
	| $(UV_COMPILE) - -c requirements/dev.lock -o requirements/build.lock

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

bench-portable: $(STAMP)
	$(BIN)/python benchmarks/bench_portable.py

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
