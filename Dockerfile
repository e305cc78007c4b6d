# syntax=docker/dockerfile:1
# Wayplan service image: HTTP on 8000, Zenoh on 7447.
#   docker build -t wayplan . && docker run -p 8000:8000 -p 7447:7447 wayplan
# No Docker engine runs in this project's CI: tests/test_dockerfile.py checks this file's
# properties, and CI runs the install and warm-up steps below as shell steps in a fresh venv.

ARG PYTHON_VERSION=3.12

# ---------------------------------------------------------------- build stage
FROM python:${PYTHON_VERSION}-slim AS build
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    NUMBA_CACHE_DIR=/opt/numba-cache
RUN python -m venv /opt/wayplan
WORKDIR /src
COPY pyproject.toml README.md ./
COPY service ./service
COPY clients ./clients
RUN /opt/wayplan/bin/pip install .
# Compile every kernel now, into the fixed cache the runtime stage reads, so the first
# request does not pay for numba compilation. The cache is keyed on the installed source
# paths, which are the same in both stages (and on the CPU: another CPU model recompiles).
RUN /opt/wayplan/bin/python -c "from wayplan.engine import Engine; from wayplan.settings import WayplanSettings; Engine(WayplanSettings()).warmup()" \
    && test -n "$(ls -A "$NUMBA_CACHE_DIR")"

# -------------------------------------------------------------- runtime stage
FROM python:${PYTHON_VERSION}-slim AS runtime
RUN groupadd --system --gid 10001 wayplan \
    && useradd --system --uid 10001 --gid 10001 --no-create-home --shell /usr/sbin/nologin wayplan
COPY --from=build /opt/wayplan /opt/wayplan
# The code stays root-owned; the cache is the service user's, so a CPU that needs a
# recompile can still write it.
COPY --from=build --chown=10001:10001 /opt/numba-cache /opt/numba-cache
ENV PATH=/opt/wayplan/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/opt/numba-cache \
    WAYPLAN_PORT=8000 \
    WAYPLAN_ZENOH_LISTEN=tcp/0.0.0.0:7447
USER wayplan
EXPOSE 8000 7447
# python, not curl: the slim image has no curl. WAYPLAN_PORT is the port serve listens on.
HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import os, sys, urllib.request; port = os.environ.get('WAYPLAN_PORT', '8000'); sys.exit(urllib.request.urlopen('http://127.0.0.1:' + port + '/healthz', timeout=2).status != 200)"]
ENTRYPOINT ["wayplan", "serve", "--host", "0.0.0.0"]
