# Production topology (DESIGN.md §2): PostgreSQL + Redis + API + N scoring workers + one beat.
#
#   SECRET_KEY=$(python -c 'import secrets; print(secrets.token_urlsafe(48))') docker compose up -d --build
#   docker compose up -d --scale worker=4        # more scoring workers (any host with DB + broker access)
#   docker compose run --rm migrate drivebench dataset load /data/benchmark   # (mount the folder)
#
# Every process is configured only by environment variables; no volume is shared between the
# application containers (the database holds all state, uploads, ground truth and plots).

x-app-environment: &app-environment
  ENVIRONMENT: production
  DATABASE_URL: postgresql://drivebench:${POSTGRES_PASSWORD:-drivebench}@postgres:5432/drivebench
  BROKER_URL: redis://redis:6379/0
  SECRET_KEY: ${SECRET_KEY:?set SECRET_KEY to a random string of at least 32 characters}
  LEASE_S: ${LEASE_S:-900}
  QUEUED_RESEND_S: ${QUEUED_RESEND_S:-300}
  MAX_ATTEMPTS: ${MAX_ATTEMPTS:-3}

x-app: &app
  build: .
  image: drivebench:latest
  restart: unless-stopped
  environment: *app-environment

services:
  postgres:
    image: postgres:16
    restart: unless-stopped
    environment:
      POSTGRES_USER: drivebench
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-drivebench}
      POSTGRES_DB: drivebench
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U drivebench -d drivebench"]
      interval: 5s
      timeout: 5s
      retries: 20

  redis:
    image: redis:7
    restart: unless-stopped
    # Broker only (no results are stored in Redis): keep messages across a Redis restart.
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 5s
      retries: 20

  migrate:
    <<: *app
    restart: "no"
    command: ["drivebench", "db", "upgrade"]
    depends_on:
      postgres:
        condition: service_healthy

  api:
    <<: *app
    command: ["drivebench", "api", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    ports:
      - "${API_PORT:-8000}:8000"
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
    # Readiness (database and broker reachable) answers in milliseconds; liveness is
    # /api/v1/health/live. Prometheus scrapes http://api:8000/-/metrics.
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health/ready', timeout=1)"
      interval: 10s
      timeout: 2s
      retries: 6
      start_period: 20s

  worker:
    # Scalable: no container name, no published port (`docker compose up --scale worker=N`).
    <<: *app
    command: ["drivebench", "worker", "--concurrency", "2"]
    # Each worker serves its own metrics (all its pool processes) on WORKER_METRICS_PORT for
    # Prometheus (discover the replicas by DNS: `tasks.worker` / `worker` on the compose network);
    # the healthcheck asks the same port, so a hung main process is seen as unhealthy.
    environment:
      <<: *app-environment
      WORKER_METRICS_PORT: "9101"
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:9101/metrics', timeout=1)"
      interval: 15s
      timeout: 2s
      retries: 4
      start_period: 30s
    # Celery's warm shutdown lets a running task finish: the grace period exceeds the task's hard
    # time limit (2/3 of LEASE_S = 600 s by default), so a stop never kills a task mid-way.
    stop_grace_period: 660s
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy

  beat:
    # Exactly one: Celery beat schedules `submissions.sweep` on the workers (re-sends lost queued
    # work, re-queues expired leases, fails a submission after MAX_ATTEMPTS).
    <<: *app
    command: ["drivebench", "sweeper", "--beat", "--schedule", "/tmp/drivebench-beat-schedule"]
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy

volumes:
  pgdata:
  redisdata:
