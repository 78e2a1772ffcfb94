# Yarn Margin on one edge box: the API and the capture worker, sharing one volume for the database
# and the worker's durable queue. Settings: docs/settings.md; camera and stations: docs/worker.md.
#   YARN_WORKER_KEY=... YARN_WORKER_KEY_ENTRY=writer:<sha256> YARN_READER_KEY_ENTRY=reader:<sha256> docker compose up -d
# (`yarn-margin keys new --role writer`, and `--role reader` for the MES and dashboard reads). ./config holds the
# plant's layout.yaml, patrol.yaml (camera.source: v4l2, device /dev/video0) and calibration.yaml: see
# config/README.md.
services:
  api:
    build: .
    image: yarn-margin:latest
    command: ["yarn-margin", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      YARN_LAYOUT: /config/layout.yaml
      YARN_CALIBRATION: /config/calibration.yaml  # POST /measure
      # The worker's writer key, and a reader key for the MES and the dashboard (optional: empty is skipped).
      YARN_API_KEYS: ${YARN_WORKER_KEY_ENTRY:?set YARN_WORKER_KEY_ENTRY to the worker key's writer entry},${YARN_READER_KEY_ENTRY:-}
      YARN_AUTO_UPGRADE: "true"
    volumes:
      - yarn-data:/data
      - ./config:/config:ro
    ports:
      - "8000:8000"
    restart: unless-stopped
    healthcheck:
      # The service itself (database, schema, layout), not the cameras: a stalled camera must not mark the
      # API unhealthy (and restart it) while the MES read still works. The worker's check covers the camera.
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health/ready?cameras=false', timeout=5)"]
      interval: 30s
      timeout: 10s
      retries: 3
      start_period: 20s

  worker:
    image: yarn-margin:latest
    depends_on:
      api:
        condition: service_started
    command: ["yarn-margin", "worker", "--api", "http://api:8000"]
    environment:
      YARN_PATROL: /config/patrol.yaml
      YARN_WORKER_KEY: ${YARN_WORKER_KEY:?set YARN_WORKER_KEY to a writer key}
      YARN_WORKER_ID: robot-1
    volumes:
      - yarn-data:/data
      - ./config:/config:ro
    devices:
      - /dev/video0:/dev/video0
    group_add:
      - video
    # Decoded frames go from the capture process to the worker through shared memory: 4 slots of 12 MB for the
    # 3840x1080 camera (worker/ring.py), and from the worker to its measuring processes, one slot more than
    # there are processes (worker/measuring.py; 62 MB for the most, 4). Docker's default /dev/shm is 64 MB;
    # the worker falls back to slower paths, with a warning, where it cannot have them.
    shm_size: 192m
    stop_signal: SIGTERM
    stop_grace_period: 30s  # the worker flushes its queue on SIGTERM
    restart: unless-stopped
    healthcheck:
      # Healthy while the API sees this worker's camera frames (/health/ready checks their age).
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://api:8000/health/ready', timeout=5)"]
      interval: 30s
      timeout: 10s
      retries: 3
      start_period: 60s

volumes:
  yarn-data:
