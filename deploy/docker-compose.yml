# The distributed deployment: one container per service, joined by a Zenoh router with
# username/password authentication and access control (deploy/zenoh/router.json5).
#
#   deploy/up.sh                       # build the image, start the stack, follow the run
#   DOM_CLOCK=realtime deploy/up.sh    # the same on the wall clock
#
# One image (dom:latest, deploy/image/build.sh); every container runs `dom serve <service>`
# with its own client config (its credentials) from deploy/zenoh/. Health = the service's
# liveliness token (`dom health alive <service>`), seen through the router with the service's
# own credentials. Start order: router → target/planner/transfer → perception, regulation,
# actuation, recorder, dashboard, foxglove, monitor → plant (in lockstep the plant's first frame must
# find every consumer listening). The run's report (monitor) and recording (recorder) land in
# ${DOM_OUT:-./out}/${DOM_RUN:-run}/ on the host.
#
# Variables: DOM_SCENARIO (name in sim/scenarios, default narrow-passage), DOM_CLOCK
# (lockstep | realtime, default lockstep), DOM_RUN (output folder name), DOM_OUT (host dir),
# DOM_DASHBOARD_PORT (default 8090), DOM_FOXGLOVE_PORT (the live Foxglove view, default 8765),
# DOM_ROUTER_PORT (host port of the router, 127.0.0.1 only, default 7447), DOM_UID / DOM_GID
# (the containers' user, default root), RUST_LOG.
version: "2.4"

x-dom: &dom
  image: dom:latest
  # as the calling user (up.sh and test.sh set these), so the output in ${DOM_OUT} is theirs
  user: "${DOM_UID:-0}:${DOM_GID:-0}"
  restart: unless-stopped
  stop_grace_period: 10s
  environment:
    RUST_LOG: ${RUST_LOG:-warn,dom=info}
  volumes:
    - ./zenoh:/etc/dom/zenoh:ro
    - ../sim/scenarios:/etc/dom/scenarios:ro
    - ${DOM_OUT:-./out}:/data

# CPU weight (cgroup cpu.shares, default 1024) of the containers on the arms' realtime path:
# the router, actuation and the plant (the simulated hardware) keep their 25-30 Hz streams
# going when planning or recording load the host; the arms fault when their command stream
# stalls for 100 ms.
x-realtime-cpu: &realtime_cpu 4096

x-health: &health
  interval: 2s
  timeout: 10s
  retries: 10
  start_period: 3s

services:
  router:
    <<: *dom
    command: ["serve", "router", "--zenoh", "/etc/dom/zenoh/router.json5"]
    cpu_shares: *realtime_cpu
    ports:
      - "127.0.0.1:${DOM_ROUTER_PORT:-7447}:7447"
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "router", "--zenoh", "/etc/dom/zenoh/client-monitor.json5"]

  target:
    <<: *dom
    command: ["serve", "target", "--zenoh", "/etc/dom/zenoh/client-target.json5"]
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "target", "--zenoh", "/etc/dom/zenoh/client-target.json5"]

  planner:
    <<: *dom
    command: ["serve", "planner", "--zenoh", "/etc/dom/zenoh/client-planner.json5"]
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "planner", "--zenoh", "/etc/dom/zenoh/client-planner.json5"]

  transfer:
    <<: *dom
    command: ["serve", "transfer", "--zenoh", "/etc/dom/zenoh/client-transfer.json5"]
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "transfer", "--zenoh", "/etc/dom/zenoh/client-transfer.json5"]

  perception:
    <<: *dom
    command: ["serve", "perception", "--scenario", "/etc/dom/scenarios/${DOM_SCENARIO:-narrow-passage}.toml",
              "--zenoh", "/etc/dom/zenoh/client-perception.json5"]
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "perception", "--zenoh", "/etc/dom/zenoh/client-perception.json5"]

  regulation:
    <<: *dom
    command: ["serve", "regulation", "--scenario", "/etc/dom/scenarios/${DOM_SCENARIO:-narrow-passage}.toml",
              "--clock", "${DOM_CLOCK:-lockstep}", "--zenoh", "/etc/dom/zenoh/client-regulation.json5"]
    depends_on:
      target: { condition: service_healthy }
      planner: { condition: service_healthy }
      transfer: { condition: service_healthy }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "regulation", "--zenoh", "/etc/dom/zenoh/client-regulation.json5"]

  actuation:
    <<: *dom
    cpu_shares: *realtime_cpu
    command: ["serve", "actuation", "--scenario", "/etc/dom/scenarios/${DOM_SCENARIO:-narrow-passage}.toml",
              "--clock", "${DOM_CLOCK:-lockstep}", "--zenoh", "/etc/dom/zenoh/client-actuation.json5"]
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "actuation", "--zenoh", "/etc/dom/zenoh/client-actuation.json5"]

  recorder:
    <<: *dom
    command: ["serve", "recorder", "--out", "/data/${DOM_RUN:-run}/recording.mcap",
              "--zenoh", "/etc/dom/zenoh/client-recorder.json5"]
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "recorder", "--zenoh", "/etc/dom/zenoh/client-recorder.json5"]

  dashboard:
    <<: *dom
    command: ["serve", "dashboard", "--http", "0.0.0.0:8090",
              "--scenario", "/etc/dom/scenarios/${DOM_SCENARIO:-narrow-passage}.toml",
              "--zenoh", "/etc/dom/zenoh/client-dashboard.json5"]
    ports:
      - "127.0.0.1:${DOM_DASHBOARD_PORT:-8090}:8090"
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "dashboard", "--zenoh", "/etc/dom/zenoh/client-dashboard.json5"]

  # the live Foxglove view (read-only): ws://127.0.0.1:${DOM_FOXGLOVE_PORT:-8765} in the Foxglove app
  foxglove:
    <<: *dom
    command: ["serve", "foxglove", "--bind", "0.0.0.0", "--port", "8765",
              "--zenoh", "/etc/dom/zenoh/client-foxglove.json5"]
    ports:
      - "127.0.0.1:${DOM_FOXGLOVE_PORT:-8765}:8765"
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "foxglove", "--zenoh", "/etc/dom/zenoh/client-foxglove.json5"]

  # the run's report, from the plant's truth (like `dom run`): exits when the task ends
  monitor:
    <<: *dom
    restart: "no"
    command: ["monitor", "/etc/dom/scenarios/${DOM_SCENARIO:-narrow-passage}.toml",
              "--clock", "${DOM_CLOCK:-lockstep}", "--out", "/data/${DOM_RUN:-run}",
              "--zenoh", "/etc/dom/zenoh/client-monitor.json5"]
    depends_on: { router: { condition: service_healthy } }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "cli", "--zenoh", "/etc/dom/zenoh/client-monitor.json5"]

  plant:
    <<: *dom
    restart: on-failure
    cpu_shares: *realtime_cpu
    command: ["serve", "plant", "--scenario", "/etc/dom/scenarios/${DOM_SCENARIO:-narrow-passage}.toml",
              "--clock", "${DOM_CLOCK:-lockstep}", "--zenoh", "/etc/dom/zenoh/client-plant.json5"]
    depends_on:
      perception: { condition: service_healthy }
      regulation: { condition: service_healthy }
      actuation: { condition: service_healthy }
      recorder: { condition: service_healthy }
      dashboard: { condition: service_healthy }
      foxglove: { condition: service_healthy }
      monitor: { condition: service_healthy }
    healthcheck:
      <<: *health
      test: ["CMD", "/usr/local/bin/dom", "health", "alive", "plant", "--zenoh", "/etc/dom/zenoh/client-plant.json5"]
