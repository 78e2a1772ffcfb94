# Yarn Margin: API and capture worker in one slim image (opencv-python-headless: no X11/GL libraries).
FROM python:3.11-slim

# NUMBA_CACHE_DIR: the measurement's kernels (app/core/vision/kernels.py) are compiled into it as the image is built
# (`yarn-margin warm-up`, below), so that a container's first start loads them in a second instead of compiling them
# (5-10 s). numba keys that cache by the CPU: on a host with another CPU the first start compiles them again, and
# the folder is the service user's so that it can.
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    YARN_DATABASE_URL=sqlite:////data/yarn-margin.db YARN_QUEUE_PATH=/data/worker-queue.db \
    NUMBA_CACHE_DIR=/opt/yarn-margin/numba-cache

WORKDIR /opt/yarn-margin
COPY pyproject.toml README.md ./
COPY app ./app
COPY worker ./worker
# Not editable: the migrations and the example shop ship inside the package (app/migrations, app/examples).
RUN pip install . \
    && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin yarn \
    && mkdir -p /data && chown yarn /data \
    && yarn-margin warm-up && chown -R yarn "$NUMBA_CACHE_DIR"

# The camera: the worker's user must be able to open /dev/video*; compose adds the video group.
USER yarn
VOLUME ["/data"]
EXPOSE 8000
CMD ["yarn-margin", "serve", "--host", "0.0.0.0", "--port", "8000"]
