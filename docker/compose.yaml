# The planning service behind nginx:  docker compose -f docker/compose.yaml up --build
# Then http://localhost:8080/ (the viewer), /docs, /v1/plan. Scale with
#   docker compose -f docker/compose.yaml up -d --scale planner=5 && \
#   docker compose -f docker/compose.yaml restart nginx
# (nginx resolves the replicas' addresses when it starts).
#
# Sizing: each replica runs one uvicorn process and HIIKA_WORKERS planning processes; give it
# as many CPUs as workers. The request limits (waypoints, samples, body size) bound the memory
# of one plan; 1 GiB holds two workers with room to spare.

x-planner-env: &planner-env
  HIIKA_WORKERS: "${HIIKA_WORKERS:-2}"
  HIIKA_QUEUE_LIMIT: "${HIIKA_QUEUE_LIMIT:-8}"
  HIIKA_RETRY_AFTER_S: "1"
  HIIKA_MAX_BODY_BYTES: "2000000"
  HIIKA_MAX_WAYPOINTS: "2000"
  HIIKA_MAX_SAMPLES: "100000"
  HIIKA_DEFAULT_DEADLINE_S: "10"
  HIIKA_MAX_DEADLINE_S: "30"
  HIIKA_LOG_LEVEL: "${HIIKA_LOG_LEVEL:-info}"
  HIIKA_LOG_JSON: "true"
  # To require "Authorization: Bearer <token>" on /v1/*, add HIIKA_AUTH_TOKEN here (an empty
  # value is not "no token").

services:
  planner:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: hiika-planner:latest
    environment: *planner-env
    expose:
      - "8000"
    init: true
    read_only: true
    tmpfs:
      - /tmp:size=64m
    restart: unless-stopped
    stop_grace_period: 20s
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request as u; u.urlopen('http://127.0.0.1:8000/readyz', timeout=2)"]
      interval: 10s
      timeout: 3s
      start_period: 30s
      retries: 3
    deploy:
      mode: replicated  # the default, but podman-compose starts one container without it
      replicas: 3
      resources:
        limits:
          cpus: "2"
          memory: 1g

  nginx:
    image: nginx:1.27-alpine
    # HIIKA_PUBLISH: where the host listens, [ADDRESS:]PORT (default 8080 on every interface;
    # 127.0.0.1:8080 for this host only).
    ports:
      - "${HIIKA_PUBLISH:-8080}:8080"
    volumes:
      - ./nginx.conf:/etc/nginx/nginx.conf:ro
    depends_on:
      planner:
        condition: service_healthy
    read_only: true
    tmpfs:
      - /tmp:size=64m
      - /var/cache/nginx:size=16m
      - /var/run:size=1m
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:8080/nginx-health"]
      interval: 10s
      timeout: 3s
      retries: 3
    deploy:
      resources:
        limits:
          cpus: "1"
          memory: 256m
