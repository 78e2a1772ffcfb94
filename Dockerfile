# Yarn Margin: API and capture worker in one slim image (opencv-python-headless: no X11/GL libraries).
FROM python:3.11-slim

# NUMBA_CACHE_DIR: the edge kernels (app/core/vision/kernels.py) compile once and are cached there, in the volume,
# so that a restarted container loads them in a second instead of compiling again.
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    YARN_DATABASE_URL=sqlite:////data/yarn-margin.db YARN_QUEUE_PATH=/data/worker-queue.db \
    NUMBA_CACHE_DIR=/data/numba-cache

WORKDIR /opt/yarn-margin
COPY pyproject.toml README.md ./
COPY app ./app
COPY worker ./worker
# Not editable: the migrations and the example shop ship inside the package (app/migrations, app/examples).
RUN pip install . \
    && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin yarn \
    && mkdir -p /data && chown yarn /data

# The camera: the worker's user must be able to open /dev/video*; compose adds the video group.
USER yarn
VOLUME ["/data"]
EXPOSE 8000
CMD ["yarn-margin", "serve", "--host", "0.0.0.0", "--port", "8000"]
