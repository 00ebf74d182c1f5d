# Multi-stage build: release binary, then a slim non-root runtime.
# Build from the repository root: docker build -f docker/Dockerfile -t swayfit .
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src ./src
# sqlx::migrate! embeds the schema at compile time; cargo reads every
# declared target's folder even for one binary.
COPY migrations ./migrations
COPY benches ./benches
COPY examples ./examples
COPY tests ./tests
RUN cargo build --release --locked --bin swayfit

FROM debian:bookworm-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends curl ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin swayfit \
    && mkdir -p /data && chown swayfit /data
COPY --from=build /src/target/release/swayfit /usr/local/bin/swayfit
USER swayfit
WORKDIR /data
VOLUME ["/data"]
ENV SWAYFIT_DATABASE_URL=sqlite:///data/swayfit.db
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=3s --start-period=10s --retries=3 \
    CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["swayfit"]
CMD ["serve", "--addr", "0.0.0.0:8080"]
