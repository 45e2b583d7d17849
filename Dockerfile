# usv-colav: the avoidance service, to run beside an autopilot.
#   docker build -t usv-colav .                       # runtime image (no plotting)
#   docker build --build-arg EXTRAS=report -t usv-colav:report .   # + matplotlib for `usv-colav report`
#   docker run --rm --network host -v $PWD/config:/config:ro usv-colav run --config /config/usv-colav.toml
#   make docker-smoke                                 # build + check-config + a short loop against the plant
# Ports (all configurable in the TOML or by USV_COLAV__SECTION__KEY environment variables; the image
# binds AIS and Zenoh on 0.0.0.0 so that published ports (-p) reach them):
#   MAVLink   whatever `mavlink.url` says, e.g. udpin:0.0.0.0:14550 (UDP) or tcp:AUTOPILOT:5760,
#             or a serial device passed with --device /dev/ttyUSB0
#   AIS NMEA  UDP 10110 (`ais.nmea_udp`), the conventional NMEA-over-UDP port
#   Zenoh     TCP 7447 (`zenoh.listen`), peers/routers connect here to subscribe to usv/<vessel>/colav/**
# The base is pinned to a patch release and Debian release; for a boat, pin it by digest too
# (--build-arg PYTHON_IMAGE=python:3.11.11-slim-bookworm@sha256:...).
ARG PYTHON_IMAGE=python:3.11.11-slim-bookworm

FROM ${PYTHON_IMAGE} AS build
ARG EXTRAS=""
WORKDIR /src
COPY pyproject.toml README.md LICENSE ./
COPY service ./service
COPY protocols ./protocols
COPY sim ./sim
RUN apt-get update && apt-get install -y --no-install-recommends binutils && rm -rf /var/lib/apt/lists/*
RUN python -m pip install --no-cache-dir --prefix=/install ".${EXTRAS:+[$EXTRAS]}"
# trim what the service never loads: pymavlink's other dialects (it uses v20/ardupilotmega only, ~87 MB),
# the packages' test suites, llvmlite's symbol tables (the .pyc files stay: the non-root user cannot
# write them, so without them every start would recompile pymavlink's 8 MB dialect)
RUN cd /install/lib/python3.11/site-packages \
 && rm -rf pymavlink/dialects/v10 numba/tests llvmlite/tests \
 && find pymavlink/dialects/v20 -maxdepth 1 -type f ! -name __init__.py ! -name ardupilotmega.py -delete \
 && find pymavlink/dialects/v20/__pycache__ -type f ! -name '__init__*' ! -name 'ardupilotmega*' -delete \
 && find numpy -type d -name tests -prune -exec rm -rf {} + \
 && strip --strip-unneeded llvmlite/binding/libllvmlite.so

FROM ${PYTHON_IMAGE}
# NUMBA_CPU_NAME=generic: the kernels compiled at build time are keyed on a generic x86-64 CPU (no
# host-specific features), so the baked cache is valid on any CPU that runs the image, not just on
# the build host's model (without it, another CPU model recompiles at every start: ~20-120 s)
# The listeners stay where the shipped config puts them (127.0.0.1): with --network host, a 0.0.0.0
# default here would open the unauthenticated NMEA input and Zenoh on every interface of the boat's
# computer.  To publish them from a bridge network, opt in (README, Docker).
ENV MAVLINK20=1 MAVLINK_DIALECT=ardupilotmega PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/var/cache/usv-colav/numba NUMBA_CPU_NAME=generic
COPY --from=build /install /usr/local
COPY config /config
# compile the decision core's numba kernels at build time, so the first decision on the boat is fast
RUN useradd --system --uid 10001 --home-dir /var/lib/usv-colav --create-home colav \
 && mkdir -p /var/lib/usv-colav/runs "$NUMBA_CACHE_DIR" \
 && usv-colav warm-up \
 && chown -R colav /var/lib/usv-colav /var/cache/usv-colav
USER colav
WORKDIR /var/lib/usv-colav
EXPOSE 14550/udp 10110/udp 7447/tcp
VOLUME ["/config", "/var/lib/usv-colav/runs"]
ENTRYPOINT ["usv-colav"]
CMD ["run", "--config", "/config/usv-colav.toml"]
