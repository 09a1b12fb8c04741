# syntax=docker/dockerfile:1
# Build stage: dependencies are compiled in their own layer, so source edits rebuild only wheelopt.
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
RUN mkdir -p src examples \
    && echo 'fn main() {}' > src/main.rs \
    && touch src/lib.rs \
    && cargo build --release --locked \
    && rm -rf src target/release/deps/wheelopt* target/release/.fingerprint/wheelopt-*
COPY src src
# The OpenAPI document and the benchmark embed the example requests.
COPY examples examples
RUN cargo build --release --locked

# Runtime stage: a slim image with the binary alone, run as an unprivileged user.
FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --no-create-home --shell /usr/sbin/nologin wheelopt
COPY --from=build /src/target/release/wheelopt /usr/local/bin/wheelopt
COPY examples /usr/share/wheelopt/examples
USER 10001
# Inside the container the service listens on all interfaces; publish it with -p 8080:8080.
ENV WHEELOPT_ADDR=0.0.0.0:8080
EXPOSE 8080
# The binary probes its own /healthz (no curl in the image).
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 CMD ["wheelopt", "healthcheck"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["wheelopt"]
CMD ["serve"]
