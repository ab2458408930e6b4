# The stylize service: bundled models, embedded store, no torch.
#   docker build -f docker/Dockerfile -t stylize .        (from the repository root)
#   docker run -p 8000:8000 -v stylize-data:/data stylize
# The base dependencies are exactly what serving needs; torch lives in the `train` extra and
# is not installed here. Layers: the pinned dependencies first (docker/requirements.lock,
# ~570 MB, rebuilt only when the lock changes), then the sources (a few MB, every edit).
#
# The base image: pin it by digest for reproducible builds, e.g.
#   docker buildx imagetools inspect python:3.11-slim-bookworm   (prints the digest)
#   docker build --build-arg PYTHON_IMAGE=python:3.11-slim-bookworm@sha256:<digest> ...
ARG PYTHON_IMAGE=python:3.11-slim-bookworm
FROM ${PYTHON_IMAGE}

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /src
COPY docker/requirements.lock ./
RUN pip install --no-deps -r requirements.lock

COPY pyproject.toml README.md ./
COPY motion ./motion
COPY pose2d ./pose2d
COPY model ./model
COPY service ./service
# --no-deps: everything it needs is in the layer above; pip check proves the lock complete.
# The Swagger UI's LICENSE/NOTICE and favicon and the model card ship as package data.
RUN pip install --no-deps . \
    && pip check \
    && python -c "import sys, service.app; sys.exit('torch' in sys.modules)" \
    && python -c "import service, model, pathlib as p; s = p.Path(service.__file__).parent / 'static/swagger-ui'; m = p.Path(model.__file__).parent / 'bundled/MODEL_CARD.md'; assert all((s / f).is_file() for f in ('LICENSE', 'NOTICE', 'favicon-32x32.png')) and m.is_file()" \
    && useradd --create-home --uid 10001 --shell /usr/sbin/nologin stylize \
    && mkdir -p /data && chown stylize:stylize /data

USER stylize
WORKDIR /home/stylize
ENV STYLIZE_DATA_DIR=/data
VOLUME ["/data"]
EXPOSE 8000

# /healthz answers at once even while every worker is busy; python is the only tool on slim.
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import urllib.request, sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4).status != 200)"]

CMD ["stylize", "serve", "--host", "0.0.0.0", "--port", "8000"]
