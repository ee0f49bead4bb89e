# The rowsim stack: a Zenoh router, the metrics API, the clock, N vehicle agents and (for AIM) the
# intersection manager, one image.
#
#   docker compose up                                   # a demo run with 2 vehicle agents
#   ROWSIM_STRATEGY=aim docker compose up               # AIM: the intersection manager takes part
#   ROWSIM_AGENTS=4 docker compose up                   # 4 agents (the clock waits for ROWSIM_AGENTS)
#   ROWSIM_AGENTS=4 docker compose up --scale vehicle_agent=4
#   curl -s localhost:8000/api/v1/runs/demo
#
# Every setting is an environment variable with a default (README, "The stack"); the clock starts
# tick 1 once ROWSIM_AGENTS vehicle-agent processes are alive, so keep it equal to the scale.
#
# The bus is authenticated (docs/architecture.md, "Security"): generate its credentials once, and
# give compose the file (never commit it; .secrets/ is in .gitignore):
#
#   python -m shared.bus.access --write .secrets/bus.env
#   podman-compose --env-file .secrets/bus.env up       # or: docker compose --env-file ... up
#
# Without them compose refuses to start (each ${ROWSIM_BUS_PW_*:?...} below says what to run). The
# router is given every password; every other service only its own.

x-rowsim: &rowsim
  build: .
  image: ${ROWSIM_IMAGE:-localhost/rowsim:latest}
  init: true          # a real PID 1: forwards SIGTERM, reaps children
  restart: "no"       # a bad setting exits 2 with its reason; it must not loop
  stop_grace_period: 10s
  environment: &env
    ROWSIM_ROUTER: tcp/router:7447
    ROWSIM_RUN_ID: ${ROWSIM_RUN_ID:-demo}
    ROWSIM_AGENTS: ${ROWSIM_AGENTS:-2}
    ROWSIM_STRATEGY: ${ROWSIM_STRATEGY:-rss}
    ROWSIM_RATE: ${ROWSIM_RATE:-400}
    ROWSIM_DURATION: ${ROWSIM_DURATION:-120}
    ROWSIM_SEED: ${ROWSIM_SEED:-1}
    ROWSIM_MAX_DRAIN: ${ROWSIM_MAX_DRAIN:-300}
    ROWSIM_LOG_LEVEL: ${ROWSIM_LOG_LEVEL:-INFO}

x-router-healthy: &router-healthy
  router:
    condition: service_healthy

services:
  router:
    <<: *rowsim
    command: ["python", "-m", "services.router", "--listen", "tcp/0.0.0.0:7447"]
    environment:  # every user's password: the router checks them
      <<: *env
      ROWSIM_BUS_PW_CLOCK: "${ROWSIM_BUS_PW_CLOCK:?no bus credentials - run python -m shared.bus.access --write .secrets/bus.env, then compose --env-file .secrets/bus.env up}"
      ROWSIM_BUS_PW_METRICS: "${ROWSIM_BUS_PW_METRICS:?no bus credentials - run python -m shared.bus.access --write .secrets/bus.env, then compose --env-file .secrets/bus.env up}"
      ROWSIM_BUS_PW_INTERSECTION_MANAGER: "${ROWSIM_BUS_PW_INTERSECTION_MANAGER:?no bus credentials - run python -m shared.bus.access --write .secrets/bus.env, then compose --env-file .secrets/bus.env up}"
      ROWSIM_BUS_PW_AGENT: "${ROWSIM_BUS_PW_AGENT:?no bus credentials - run python -m shared.bus.access --write .secrets/bus.env, then compose --env-file .secrets/bus.env up}"
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 7447), 2).close()"]
      interval: 2s
      timeout: 3s
      retries: 15
      start_period: 10s

  metrics_api:
    <<: *rowsim
    command: ["python", "-m", "services.metrics_api", "--host", "0.0.0.0", "--port", "8000", "--db", "/data/rowsim.sqlite"]
    environment:
      <<: *env
      ROWSIM_API_TOKEN: ${ROWSIM_API_TOKEN:-}   # given: every route but health/ready needs it (README)
      ROWSIM_BUS_USER: metrics
      ROWSIM_BUS_PASSWORD: "${ROWSIM_BUS_PW_METRICS:?no bus credentials - run python -m shared.bus.access --write .secrets/bus.env, then compose --env-file .secrets/bus.env up}"
    ports:
      - "127.0.0.1:${ROWSIM_PORT:-8000}:8000"  # this machine only; add a token (ROWSIM_API_TOKEN) before publishing wider
    depends_on:
      <<: *router-healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request as u; u.urlopen('http://127.0.0.1:8000/api/v1/ready', timeout=2)"]
      interval: 2s
      timeout: 3s
      retries: 15
      start_period: 10s

  clock:
    <<: *rowsim
    command: ["python", "-m", "services.clock"]
    environment:
      <<: *env
      # the clock also waits for this itself: podman before 4.6 ignores `condition: service_healthy`
      ROWSIM_WAIT_FOR: http://metrics_api:8000/api/v1/ready
      ROWSIM_BUS_USER: clock
      ROWSIM_BUS_PASSWORD: "${ROWSIM_BUS_PW_CLOCK:?no bus credentials - run python -m shared.bus.access --write .secrets/bus.env, then compose --env-file .secrets/bus.env up}"
    depends_on:
      <<: *router-healthy
      metrics_api:
        condition: service_healthy

  # A strategy with infrastructure (AIM) has an intersection manager in its run, which the clock
  # waits for before tick 1; for any other strategy this container has nothing to do and exits 0
  # at once (python -m services.intersection_manager reads ROWSIM_STRATEGY).
  intersection_manager:
    <<: *rowsim
    command: ["python", "-m", "services.intersection_manager"]
    environment:
      <<: *env
      ROWSIM_BUS_USER: intersection-manager
      ROWSIM_BUS_PASSWORD: "${ROWSIM_BUS_PW_INTERSECTION_MANAGER:?no bus credentials - run python -m shared.bus.access --write .secrets/bus.env, then compose --env-file .secrets/bus.env up}"
    depends_on:
      <<: *router-healthy

  vehicle_agent:
    <<: *rowsim
    command: ["python", "-m", "services.vehicle_agent"]
    environment:  # one user for every replica: their names (container host names) are not known in advance
      <<: *env
      ROWSIM_BUS_USER: agent
      ROWSIM_BUS_PASSWORD: "${ROWSIM_BUS_PW_AGENT:?no bus credentials - run python -m shared.bus.access --write .secrets/bus.env, then compose --env-file .secrets/bus.env up}"
    deploy:
      mode: replicated
      replicas: ${ROWSIM_AGENTS:-2}
    depends_on:
      <<: *router-healthy
