# The planning service: one uvicorn process per container, planning in a process pool of
# HIIKA_WORKERS processes. Build from the repository root:
#   docker build -f docker/Dockerfile -t hiika-planner .
# or let docker/compose.yaml build it.

ARG PYTHON_IMAGE=python:3.11-slim-bookworm

# ---------------------------------------------------------------------------- build
FROM ${PYTHON_IMAGE} AS build
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PYTHONDONTWRITEBYTECODE=1
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /src

# Dependencies first, read from pyproject.toml alone: this layer is rebuilt only when the
# dependencies change, not on every source edit.
COPY pyproject.toml ./
RUN python -c "import tomllib; deps = tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']; open('/tmp/requirements.txt', 'w').write('\n'.join(deps) + '\n')" \
 && pip install -r /tmp/requirements.txt

# Then the source, installed as a regular (non-editable) package: the presets, the web page and
# the example requests travel as package data.
COPY README.md ./
COPY hiika ./hiika
COPY planner ./planner
COPY api ./api
RUN pip install --no-deps . \
 && python -c "import api, hiika, planner; from api.examples import examples; assert examples(), 'example requests missing from the package'"

# ---------------------------------------------------------------------------- runtime
FROM ${PYTHON_IMAGE} AS runtime
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    HIIKA_HOST=0.0.0.0 \
    HIIKA_PORT=8000 \
    HIIKA_WORKERS=2 \
    HIIKA_LOG_JSON=true \
    NUMBA_CACHE_DIR=/tmp/numba-cache
RUN groupadd --system --gid 10001 hiika \
 && useradd --system --uid 10001 --gid hiika --no-create-home --home-dir /nonexistent \
    --shell /usr/sbin/nologin hiika
COPY --from=build /opt/venv /opt/venv
WORKDIR /app
USER 10001:10001
EXPOSE 8000

# The IK kernels are compiled by numba on first use (10-20 s on 2 cores, hence the start period)
# and cached in NUMBA_CACHE_DIR: the root file system is read-only under compose, /tmp a tmpfs.
# Each pool process warms up (so compiles, or loads the cache) before /readyz says ready.
# Ready = every pool process has imported the planner (GET /readyz answers 200). Slim images
# have no curl: urllib raises on a 503 or a refused connection, and python exits 1.
HEALTHCHECK --interval=10s --timeout=3s --start-period=120s --retries=3 \
  CMD ["python", "-c", "import os, urllib.request as u; u.urlopen('http://127.0.0.1:' + os.environ.get('HIIKA_PORT', '8000') + '/readyz', timeout=2)"]

# Exec form: python is PID 1 and gets SIGTERM itself; uvicorn drains, then the pool shuts down.
CMD ["python", "-m", "api"]
