# Two swayfit instances on one PostgreSQL database (README, "Deploying"):
#   cp docker/api-keys.example.txt docker/api-keys.txt   # then put real tokens in it
#   chmod 600 docker/api-keys.txt                        # swayfit refuses a key file others can read
#   SWAYFIT_DB_PASSWORD=$(openssl rand -hex 16) docker compose -f docker/compose.yaml up --build
# Put a load balancer (or the lab's reverse proxy with TLS) in front of
# ports 8081 and 8082; either instance may die: the other takes its fits
# over when their leases expire.
x-swayfit: &swayfit
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
    SWAYFIT_DATABASE_URL: postgres://swayfit:${SWAYFIT_DB_PASSWORD:?set SWAYFIT_DB_PASSWORD}@postgres:5432/swayfit
    SWAYFIT_API_KEY_FILE: /run/secrets/swayfit_api_keys
    SWAYFIT_RETENTION_DAYS: "365"
    RUST_LOG: info
  secrets:
    # Readable by the service user only (swayfit refuses a key file that
    # others can read); where compose ignores uid/mode for file secrets,
    # `chown 10001 docker/api-keys.txt` on the host does the same.
    - source: swayfit_api_keys
      uid: "10001"
      mode: 0400
  depends_on:
    postgres:
      condition: service_healthy
  # SIGTERM hands running fits back and exits within --shutdown-grace (5 s);
  # SIGHUP (`docker compose kill -s HUP`) reloads the key file.
  stop_signal: SIGTERM
  stop_grace_period: 30s
  restart: unless-stopped

services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: swayfit
      POSTGRES_PASSWORD: ${SWAYFIT_DB_PASSWORD:?set SWAYFIT_DB_PASSWORD}
      POSTGRES_DB: swayfit
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "swayfit", "-d", "swayfit"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  swayfit-1:
    <<: *swayfit
    ports:
      - "8081:8080"

  swayfit-2:
    <<: *swayfit
    ports:
      - "8082:8080"

secrets:
  swayfit_api_keys:
    file: ./api-keys.txt

volumes:
  postgres-data:
