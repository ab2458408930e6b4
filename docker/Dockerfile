# The stylize service: bundled models, embedded store, no torch.
#   docker build -f docker/Dockerfile -t stylize .        (from the repository root)
#   docker run -p 8000:8000 -v stylize-data:/data stylize
# Same install step as the README's quickstart (`pip install .`): the base dependencies are
# exactly what serving needs; torch lives in the `train` extra and is not installed here.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /src
COPY pyproject.toml README.md ./
COPY motion ./motion
COPY pose2d ./pose2d
COPY model ./model
COPY service ./service
RUN pip install . \
    && python -c "import sys, service.app; sys.exit('torch' in sys.modules)" \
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
