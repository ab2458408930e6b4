# Single container (the default): docker compose -f docker/compose.yaml up --build
#   The data dir (stored motions, style codes, job results) lives in the named volume.
# Scale-out: docker compose -f docker/compose.yaml --profile scale-out up --build
#   Two API processes (ports 8001 and 8002; put a load balancer in front) and two workers,
#   sharing PostgreSQL (records, jobs, keys), MinIO (blobs: uploads, results) and Redis
#   (the job queue). Any API answers for any job; a worker that dies leaves its jobs to the
#   other. More workers: --scale worker=N. Keys: docker compose ... exec api-1 stylize keys add NAME
services:
  stylize:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: stylize:latest
    ports:
      - "8000:8000"
    environment:
      STYLIZE_DATA_DIR: /data
      STYLIZE_WORKERS: "2"
      STYLIZE_QUEUE_LENGTH: "8"
      # STYLIZE_API_KEY: change-me                      # then send X-API-Key on every call
      # STYLIZE_CORS_ORIGINS: https://app.example.com   # comma-separated or a JSON list
    volumes:
      - stylize-data:/data
    restart: unless-stopped
    stop_grace_period: 15s

  # ---------------------------------------------------------------- profile: scale-out
  postgres:
    profiles: [scale-out]
    image: postgres:16-bookworm
    environment:
      POSTGRES_USER: stylize
      POSTGRES_PASSWORD: stylize          # change it (and STYLIZE_DATABASE_URL below)
      POSTGRES_DB: stylize
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "stylize"]
      interval: 5s
      retries: 20
    restart: unless-stopped

  redis:
    profiles: [scale-out]
    image: redis:7-bookworm
    # appendonly: queued jobs survive a restart of Redis too
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      retries: 20
    restart: unless-stopped

  minio:
    profiles: [scale-out]
    image: minio/minio:latest
    command: ["server", "/data"]
    environment: &minio-credentials
      MINIO_ROOT_USER: stylize
      MINIO_ROOT_PASSWORD: stylize-secret   # change it (and the AWS_* variables below)
    volumes:
      - minio-data:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      retries: 20
    restart: unless-stopped

  minio-bucket:                             # makes the bucket once, then exits
    profiles: [scale-out]
    image: minio/mc:latest
    depends_on:
      minio: { condition: service_healthy }
    environment: *minio-credentials
    entrypoint: ["sh", "-c", "mc alias set s3 http://minio:9000 \"$$MINIO_ROOT_USER\" \"$$MINIO_ROOT_PASSWORD\" && mc mb --ignore-existing s3/stylize"]

  api-1: &api
    profiles: [scale-out]
    image: stylize:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "8001:8000"
    environment: &scale-out-settings
      STYLIZE_DATABASE_URL: postgresql://stylize:stylize@postgres:5432/stylize
      STYLIZE_BLOB_URL: s3://stylize/blobs
      STYLIZE_S3_ENDPOINT_URL: http://minio:9000
      STYLIZE_QUEUE_URL: redis://redis:6379/0
      AWS_ACCESS_KEY_ID: stylize
      AWS_SECRET_ACCESS_KEY: stylize-secret
      AWS_DEFAULT_REGION: us-east-1
      STYLIZE_WORKERS: "2"                  # API: threads for the synchronous endpoints
      # STYLIZE_API_KEY: change-me
    depends_on: &backends
      postgres: { condition: service_healthy }
      redis: { condition: service_healthy }
      minio-bucket: { condition: service_completed_successfully }
    restart: unless-stopped
    stop_grace_period: 15s

  api-2:
    <<: *api
    ports:
      - "8002:8000"

  worker:
    profiles: [scale-out]
    image: stylize:latest
    command: ["stylize", "worker"]
    deploy:
      replicas: 2
    environment:
      <<: *scale-out-settings
      STYLIZE_WORKERS: "1"                  # jobs at once per worker
    depends_on: *backends
    healthcheck:
      disable: true                         # a worker serves no HTTP
    restart: unless-stopped
    # SIGTERM: running jobs stop at their next stage and go back to the queue
    stop_grace_period: 40s

volumes:
  stylize-data:
  postgres-data:
  redis-data:
  minio-data:
