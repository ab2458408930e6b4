# docker compose -f docker/compose.yaml up --build
# The data dir (stored motions, style codes, job results) lives in the named volume.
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

volumes:
  stylize-data:
