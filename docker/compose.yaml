# docker compose -f docker/compose.yaml up --build
services:
  swayfit:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "8080:8080"
    volumes:
      - swayfit-data:/data
    environment:
      SWAYFIT_DATABASE_URL: sqlite:///data/swayfit.db
      RUST_LOG: info
    stop_signal: SIGTERM
    stop_grace_period: 30s
    restart: unless-stopped

volumes:
  swayfit-data:
