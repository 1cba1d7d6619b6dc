# The planning service: one uvicorn process per container, planning in a process pool of
# HIIKA_WORKERS processes. Build from the repository root:
#   docker build -f docker/Dockerfile -t hiika-planner .
# or let docker/compose.yaml build it.

ARG PYTHON_IMAGE=python:3.11-slim-bookworm

# ---------------------------------------------------------------------------- build
FROM ${PYTHON_IMAGE} AS build
# NUMBA_CPU_NAME=generic: the kernels are compiled for the x86-64 baseline, not for the build
# machine's CPU, so that numba's cache (keyed by CPU name and features) holds on any machine
# that runs the image. The runtime stage sets the same values, the cache directories included.
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    NUMBA_CPU_NAME=generic \
    NUMBA_CACHE_DIR=/tmp/numba-cache \
    MPLCONFIGDIR=/tmp/matplotlib
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /src

# Dependencies first, the exact versions and hashes of requirements/runtime.lock (made by
# `make lock`), wheels only: this layer is rebuilt only when the lock changes.
COPY requirements/runtime.lock requirements/build.lock ./requirements/
RUN pip install --require-hashes --only-binary :all: -r requirements/runtime.lock

# Then the source, installed as a regular (non-editable) package with the locked build backend:
# the presets, the web page and the example requests travel as package data. The build
# backend and pip leave the venv afterwards (nothing imports them at run time).
COPY pyproject.toml README.md ./
COPY hiika ./hiika
COPY planner ./planner
COPY api ./api
RUN pip install --require-hashes --only-binary :all: -r requirements/build.lock \
 && pip install --no-deps --no-build-isolation . \
 && pip uninstall -y setuptools wheel \
 && python -m pip uninstall -y pip \
 && python -P -c "import api, hiika, planner; from api.examples import examples; assert examples(), 'example requests missing from the package'"

# What the runtime does not run leaves the venv: the packages' test suites (72 MB: numpy,
# scipy, numba, ...). pip has compiled every module's bytecode (kept: the root file system is
# read-only at run time, so nothing could cache it there). Then the caches that each pool process
# would otherwise fill at start, made by what it runs at start (api.worker.warm: the planner's
# imports, which load matplotlib's pyplot through toppra, and hiika.warm_up): numba's compiled IK
# kernels and matplotlib's font list, moved to /opt/warm, owned by root and read-only to the
# service. (python -P: the installed packages, not /src's; numba keys its cache by the source's
# path.)
RUN find /opt/venv/lib -depth -type d -name tests -path '*/site-packages/*' -exec rm -rf {} + \
 && python -P -c "from api.worker import warm; warm()" \
 && mkdir /opt/warm \
 && mv "$NUMBA_CACHE_DIR" /opt/warm/numba-cache \
 && mv "$MPLCONFIGDIR" /opt/warm/matplotlib \
 && chmod -R a+rX,go-w /opt/warm

# ---------------------------------------------------------------------------- runtime
FROM ${PYTHON_IMAGE} AS runtime
# The caches are on /tmp (a tmpfs under compose): numba and matplotlib use a cache directory
# only where they can write, so the entry point copies the image's (/opt/warm) there before
# python starts. Same NUMBA_CPU_NAME as the build stage: the cache entries match, and no pool
# process compiles.
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    HIIKA_HOST=0.0.0.0 \
    HIIKA_PORT=8000 \
    HIIKA_WORKERS=2 \
    HIIKA_LOG_JSON=true \
    NUMBA_CPU_NAME=generic \
    NUMBA_CACHE_DIR=/tmp/numba-cache \
    MPLCONFIGDIR=/tmp/matplotlib \
    MPLBACKEND=Agg
RUN groupadd --system --gid 10001 hiika \
 && useradd --system --uid 10001 --gid hiika --no-create-home --home-dir /nonexistent \
    --shell /usr/sbin/nologin hiika
COPY --from=build /opt/venv /opt/venv
COPY --from=build /opt/warm /opt/warm
WORKDIR /app
USER 10001:10001
EXPOSE 8000

# Ready = every pool process has imported the planner and loaded the compiled kernels (GET
# /readyz answers 200), a few seconds after start. Slim images have no curl: urllib raises on a
# 503 or a refused connection, and python exits 1.
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=3 \
  CMD ["python", "-c", "import os, urllib.request as u; u.urlopen('http://127.0.0.1:' + os.environ.get('HIIKA_PORT', '8000') + '/readyz', timeout=2)"]

# The shell copies the caches, then execs python: python is PID 1 (or init's only child) and
# gets SIGTERM itself; uvicorn drains, then the pool shuts down. Without a writable /tmp the
# copy fails, and the container exits 1 saying so (numba would find no cache it can write).
ENTRYPOINT ["/bin/sh", "-c", "{ cp -R --preserve=timestamps /opt/warm/numba-cache/. \"$NUMBA_CACHE_DIR\" && cp -R --preserve=timestamps /opt/warm/matplotlib/. \"$MPLCONFIGDIR\"; } || { echo \"error: cannot copy the compiled kernels to $NUMBA_CACHE_DIR: /tmp must be writable (mount a tmpfs there: --tmpfs /tmp, or compose's tmpfs)\" >&2; exit 1; }; exec \"$@\"", "--"]
CMD ["python", "-m", "api"]
