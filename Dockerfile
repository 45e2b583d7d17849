# usv-colav: the avoidance service, to run beside an autopilot.
#   docker build -t usv-colav .
#   docker run --rm --network host -v $PWD/config:/config:ro usv-colav run --config /config/usv-colav.toml
# Ports (all configurable in the TOML or by USV_COLAV__SECTION__KEY environment variables):
#   MAVLink   whatever `mavlink.url` says, e.g. udpin:0.0.0.0:14550 (UDP) or tcp:AUTOPILOT:5760,
#             or a serial device passed with --device /dev/ttyUSB0
#   AIS NMEA  UDP 10110 (`ais.nmea_udp`), the conventional NMEA-over-UDP port
#   Zenoh     TCP 7447 (`zenoh.listen`), peers/routers connect here to subscribe to usv/<vessel>/colav/**
FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml README.md LICENSE ./
COPY service ./service
COPY protocols ./protocols
COPY sim ./sim
RUN python -m pip install --no-cache-dir --prefix=/install '.[report]'

FROM python:3.11-slim
ENV MAVLINK20=1 MAVLINK_DIALECT=ardupilotmega PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/var/cache/usv-colav/numba
COPY --from=build /install /usr/local
COPY config /config
# compile the decision core's numba kernels at build time, so the first decision on the boat is fast
RUN useradd --system --uid 10001 --home-dir /var/lib/usv-colav --create-home colav \
 && mkdir -p /var/lib/usv-colav/runs "$NUMBA_CACHE_DIR" \
 && python -c "from service.decision import warmup; warmup()" \
 && chown -R colav /var/lib/usv-colav /var/cache/usv-colav
USER colav
WORKDIR /var/lib/usv-colav
EXPOSE 14550/udp 10110/udp 7447/tcp
VOLUME ["/config", "/var/lib/usv-colav/runs"]
ENTRYPOINT ["usv-colav"]
CMD ["run", "--config", "/config/usv-colav.toml"]
