#!/usr/bin/env bash
# The cross-container test of the distributed deployment; the last step of ./scripts/test.sh
# (so CI runs it), or by hand:
#
#   deploy/test.sh            # uses target/release/dom (cargo build --release -p dom-cli)
#   deploy/test.sh --cargo    # builds it first
#
# Needs Docker Engine, docker-compose and python3; pulls nothing (the image is imported from
# target/release/dom by deploy/image/build.sh).
#
# 1. lockstep: the whole stack in containers runs sim/scenarios/narrow-passage.toml; the
#    monitor's report must exist and be honest (a final phase, a message, frames, no service
#    errors, success consistent with the final phase); the recording must be non-empty.
# 2. access control and authentication, with the stack up: puts on an arm command key by
#    intruder, dashboard, plant and regulation never reach a subscriber holding the plant's
#    credentials, while actuation's do; a wrong password and no credentials cannot connect.
# 3. realtime: while the arms move, regulation is stopped with SIGTERM (a graceful exit);
#    from the plant's arm states both arms must be at rest within 100 ms of regulation's last
#    output; it is started again, and once it moves the arms again it is killed with SIGKILL
#    (a crash), same check; it is started again and the run must end with a clear final
#    phase (recovered or not), and no arm may fault on a broken command stream.
# 4. the router is restarted; every service's liveliness token must be back within 10 s of
#    the router being up, without the service containers restarting.
# Everything is torn down at the end, also on failure or interruption. Env:
# the lockstep run of step 1 must succeed (it is deterministic); DOM_TEST_REQUIRE_SUCCESS=1 also
# requires the realtime run of step 3, after regulation's two restarts, to succeed (off by
# default: it depends on timing, a clear final phase is required); DOM_TEST_STOP_MS (default 100) is the stop-latency limit of
# step 3; DOM_ROUTER_PORT / DOM_DASHBOARD_PORT (default 17447 / 18090) the host ports.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here"
t_start=$(date +%s)
if [[ "${1:-}" == "--cargo" ]]; then (cd .. && cargo build --release -p dom-cli); fi

# what the test needs, named when missing (rather than failing half-way)
for tool in docker docker-compose python3 objcopy ldd; do
  command -v "$tool" >/dev/null 2>&1 || { echo "deploy/test.sh: \`$tool\` is not installed" >&2; exit 2; }
done
docker info >/dev/null 2>&1 || { echo "deploy/test.sh: the Docker daemon is not reachable (is it running? may this user use it?)" >&2; exit 2; }
(cd .. && [[ -x "${DOM_BIN:-target/release/dom}" ]]) || { echo "deploy/test.sh: no ${DOM_BIN:-target/release/dom} (cargo build --release -p dom-cli, or pass --cargo)" >&2; exit 2; }

export DOM_SCENARIO=narrow-passage
export DOM_OUT="$here/out/test"
export DOM_ROUTER_PORT="${DOM_ROUTER_PORT:-17447}"
export DOM_DASHBOARD_PORT="${DOM_DASHBOARD_PORT:-18090}"
export DOM_FOXGLOVE_PORT="${DOM_FOXGLOVE_PORT:-18765}"
# the containers run as the calling user, so everything they write into deploy/out is ours
export DOM_UID="${DOM_UID:-$(id -u)}" DOM_GID="${DOM_GID:-$(id -g)}"
project=domtest
compose() { docker-compose -p "$project" -f "$here/docker-compose.yml" "$@"; }
fail() { echo "FAIL: $*" >&2; exit 1; }
step() { echo "=== [$(( $(date +%s) - t_start ))s] $*"; }
now_ns() { date +%s%N; }

cleanup() {
  rc=$?
  if [[ $rc != 0 ]]; then
    echo "--- last logs (rc=$rc)"; compose logs --tail 15 2>/dev/null | tail -120 || true
  fi
  compose down -v --remove-orphans -t 5 >/dev/null 2>&1 || true
  cat "$DOM_OUT"/stop-*.txt "$DOM_OUT"/reconnect.txt 2>/dev/null || true
  echo "=== deploy/test.sh: $([[ $rc == 0 ]] && echo PASSED || echo FAILED) in $(( $(date +%s) - t_start )) s"
}
trap cleanup EXIT
trap 'echo "deploy/test.sh: interrupted" >&2; exit 130' INT TERM

step "image"
"$here/image/build.sh"
dom="$here/.build/rootfs/usr/local/bin/dom"   # the image's binary, for host-side probes
host_probe=(--zenoh "$here/zenoh/client-monitor.json5" --connect "tcp/127.0.0.1:$DOM_ROUTER_PORT")
# a container on the stack's network, with one user's credentials
probe() { local user=$1; shift
  docker run --rm --network "${project}_default" -e RUST_LOG=error -v "$here/zenoh:/etc/dom/zenoh:ro" \
    dom:latest health "$@" --zenoh "/etc/dom/zenoh/client-$user.json5"; }

wait_monitor() { # wait_monitor TIMEOUT_S: the monitor container's exit code
  local id; id=$(compose ps -q monitor)
  timeout "$1" docker wait "$id" || fail "the monitor did not end within $1 s"
}

check_report() { # check_report DIR REQUIRE_SUCCESS(0|1)
  python3 - "$1" "$2" <<'PY'
import json, sys
d, require = sys.argv[1], sys.argv[2] == "1"
r = json.load(open(f"{d}/report.json"))
final = {"succeeded", "failed", "timed_out", "stopped"}
print(f"report: success={r['success']} final_phase={r['final_phase']} message={r['message']!r} "
      f"frames={r['frames']} duration_s={r['duration_s']:.2f} final_error={r['final_feature_error']:.1f} "
      f"plan={r['plan_method']} service_errors={r['service_errors']}")
assert r["frames"] > 0, "no frames in the report"
assert r["final_phase"] is not None, "no final phase: the run did not end with a status"
assert r["message"], "no message"
assert not r["service_errors"], r["service_errors"]
# regulation's "succeeded" must hold in the plant's truth; the other way round need not: a run
# the monitor's time limit ends in the fine phase can be inside the tolerance by truth while
# regulation, which declares success at 80 % of it (camera noise), has not yet
assert r["success"] or r["final_phase"] != "succeeded", "regulation succeeded but the truth is outside the tolerance"
if r["final_phase"] not in final:
    print(f"note: the run was ended by the monitor's time limit while regulation was {r['final_phase']}")
if require:
    assert r["success"], "the task did not succeed"
PY
}

# ---------------------------------------------------------------------------------------
step "1. lockstep run of $DOM_SCENARIO across containers"
export DOM_CLOCK=lockstep DOM_RUN=lockstep
rm -rf "$DOM_OUT"; mkdir -p "$DOM_OUT/$DOM_RUN"
compose down -v --remove-orphans >/dev/null 2>&1 || true
t0=$(date +%s)
compose up -d >/dev/null 2>&1 || { compose ps; fail "compose up"; }
step "stack up in $(( $(date +%s) - t0 )) s"
rc=$(wait_monitor 600)
step "monitor exited $rc"
[[ $rc == 0 ]] || fail "the lockstep run's monitor exited $rc (0 = the task succeeded)"
check_report "$DOM_OUT/$DOM_RUN" 1 || fail "lockstep report"
compose logs --no-log-prefix monitor | grep "phase\|\[pathset\]\|\[baseline\]" || true
# the task has ended and regulation answers every frame with a hold: the lockstep plant must
# pace itself (a frame per control period of wall time), not spin the stack at full speed
sleep 2
frames=$("$dom" health listen "dom/@v1/sim/plant/truth" --for-s 3 "${host_probe[@]}" 2>/dev/null | awk '/received/ {print $2}')
echo "idle lockstep plant after the task: ${frames:-?} frames in 3 s"
[[ -n $frames ]] && (( frames <= 150 )) || fail "the idle lockstep plant published ${frames:-?} frames in 3 s (spinning; at most 150 expected)"

# ---------------------------------------------------------------------------------------
step "2. access control and authentication"
key="dom/@v1/sim/actuation/arm/left/command"
listen_out="$DOM_OUT/acl-listen.txt"
probe plant listen "dom/@v1/*/actuation/arm/*/command" --for-s 25 --contains ACLMARK > "$listen_out" &
listener=$!
for _ in $(seq 1 100); do grep -q listening "$listen_out" 2>/dev/null && break; sleep 0.1; done
sleep 0.5
# positive control first: actuation may put arm commands (on a rig nobody drives, so no arm
# moves); then the users that may not
probe actuation put "dom/@v1/acltest/actuation/arm/left/command" --payload '{"ACLMARK":"actuation"}' --count 3 >/dev/null
for u in intruder dashboard plant regulation recorder; do
  probe "$u" put "$key" --payload "{\"ACLMARK\":\"$u\"}" --count 3 >/dev/null || fail "put as $u"
done
wait $listener
cat "$listen_out"
grep -q '"ACLMARK":"actuation"' "$listen_out" || fail "actuation's put did not arrive (the test proves nothing)"
for u in intruder dashboard plant regulation recorder; do
  grep -q "\"ACLMARK\":\"$u\"" "$listen_out" && fail "$u's put on an arm command key reached the plant's subscriber"
done
echo "ACL: only actuation's puts on arm command keys were delivered"
set +e
probe wrong-password alive router >/dev/null 2>&1; rc_wrong=$?
probe anonymous alive router >/dev/null 2>&1; rc_anon=$?
probe monitor alive router >/dev/null 2>&1; rc_ok=$?
set -e
echo "auth: right password rc=$rc_ok, wrong password rc=$rc_wrong, no credentials rc=$rc_anon (2 = cannot connect)"
[[ $rc_ok == 0 && $rc_wrong == 2 && $rc_anon == 2 ]] || fail "authentication"

# ---------------------------------------------------------------------------------------
step "3. realtime run: stop regulation mid-run (SIGTERM, then SIGKILL), start it again"
compose stop -t 10 recorder >/dev/null 2>&1 || true
[[ -s "$DOM_OUT/lockstep/recording.mcap" ]] || fail "no recording of the lockstep run"
ls -la "$DOM_OUT/lockstep"
compose down -v --remove-orphans -t 5 >/dev/null 2>&1
export DOM_CLOCK=realtime DOM_RUN=realtime
mkdir -p "$DOM_OUT/$DOM_RUN"
compose up -d >/dev/null 2>&1 || { compose ps; fail "compose up (realtime)"; }
events="$DOM_OUT/$DOM_RUN/events.jsonl"

wait_moving() { # wait_moving SINCE_NS TIMEOUT_S: regulation tracks (a status after SINCE) and an arm moves
  python3 - "$events" "$1" "$2" <<'PY'
import json, math, os, sys, time
path, since, limit = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
t_end = time.time() + limit
while time.time() < t_end:
    tracking, speed = False, {}
    if os.path.exists(path):
        for line in open(path):
            try:
                e = json.loads(line)
            except ValueError:
                continue   # a line being written
            if e["wall_ns"] <= since:
                continue
            if e["kind"] == "status":
                tracking = e["phase"] in ("tracking", "ee_path") and e["stamp_ns"] > 6e9
                if e["phase"] in ("succeeded", "failed", "timed_out", "stopped"):
                    print(f"regulation ended ({e['phase']}) before it could be stopped mid-run")
                    sys.exit(1)
            elif e["kind"] == "arm":
                speed[e["arm"]] = math.hypot(*e["velocity_m_s"])
    if tracking and any(v > 2e-3 for v in speed.values()):
        sys.exit(0)
    time.sleep(0.2)
print(f"regulation did not track with a moving arm within {limit:.0f} s")
sys.exit(1)
PY
}

# stop_regulation SIGNAL: stops regulation with SIGTERM (`compose stop`: a graceful exit) or
# SIGKILL (a crash) while the arms move; from the plant's arm states, both arms must be at rest
# within DOM_TEST_STOP_MS of regulation's last output; then regulation is started again.
stop_regulation() {
  local sig=$1 t_kill
  t_kill=$(now_ns)
  echo "$sig $t_kill" >> "$DOM_OUT/stops.txt"
  if [[ $sig == SIGTERM ]]; then
    compose stop -t 10 regulation >/dev/null 2>&1
  else
    compose kill -s SIGKILL regulation >/dev/null 2>&1
  fi
  step "regulation stopped ($sig)"
  sleep 2
  python3 - "$events" "$t_kill" "${DOM_TEST_STOP_MS:-100}" "$sig" "$DOM_OUT/stop-$sig.txt" <<'PY' || fail "$sig: arms not at rest within ${DOM_TEST_STOP_MS:-100} ms"
import json, sys, math
def lines(path):
    for l in open(path):
        try:
            yield json.loads(l)
        except ValueError:
            pass   # a line being written
ev = list(lines(sys.argv[1]))
t_kill, limit, sig, out = int(sys.argv[2]), float(sys.argv[3]), sys.argv[4], sys.argv[5]
st = [e for e in ev if e["kind"] == "status" and e["wall_ns"] <= t_kill + 2_000_000_000]
last = max(e["wall_ns"] for e in st)
last_stamp = max(e["stamp_ns"] for e in st)
arms = [e for e in ev if e["kind"] == "arm" and e["wall_ns"] > last - 200_000_000]
speed = lambda e: math.hypot(*e["velocity_m_s"])
moving_before = any(speed(e) > 1e-4 for e in arms if e["wall_ns"] <= last)
state, rest_at, rest_stamp = {}, None, None
for e in arms:
    state[e["arm"]] = speed(e)
    if e["wall_ns"] <= last:
        continue
    if len(state) == 2 and all(v < 1e-4 for v in state.values()):
        if rest_at is None:
            rest_at, rest_stamp = e["wall_ns"], e["stamp_ns"]
    else:
        rest_at = None   # moved again: not at rest yet
lat = (rest_at - last) / 1e6 if rest_at else float("inf")
lat_sim = (rest_stamp - last_stamp) / 1e6 if rest_at else float("inf")
msg = (f"stop ({sig}): arms moving before: {moving_before}; last regulation status "
       f"{(last - t_kill) / 1e6:+.0f} ms from the stop command; both arms at rest "
       f"{lat:.0f} ms (wall) / {lat_sim:.0f} ms (plant time) after it")
print(msg)
open(out, "w").write(msg + "\n")
assert moving_before, "the arms were not moving when regulation was stopped (nothing measured)"
assert lat_sim <= limit and lat <= limit + 50.0, f"at rest after {lat:.0f} ms wall / {lat_sim:.0f} ms plant time (limit {limit:.0f} ms)"
PY
  compose start regulation >/dev/null 2>&1
  step "regulation started again"
}

t_run=$(now_ns)
wait_moving "$t_run" 90 || fail "no tracking before the first stop"
stop_regulation SIGTERM
t_restart=$(now_ns)
# the restarted regulation explores and plans again from where the object is; once it tracks,
# it is crashed. The SIGKILL step is never skipped: a restarted regulation that does not
# move the arms within 60 s is a failure.
wait_moving "$t_restart" 60 || fail "regulation did not move the arms again within 60 s of its restart (SIGKILL step not run)"
stop_regulation SIGKILL
rc=$(wait_monitor 240)
step "monitor exited $rc"
# the monitor's status: 0 the task succeeded, 1 it ended without success (a clear end)
if [[ "${DOM_TEST_REQUIRE_SUCCESS:-0}" == 1 ]]; then
  [[ $rc == 0 ]] || fail "the realtime run did not succeed (monitor exit status $rc)"
else
  [[ $rc == 0 || $rc == 1 ]] || fail "the monitor exited $rc (an error, not a run's end)"
fi
python3 - "$events" "$t_restart" "$DOM_OUT/stops.txt" <<'PY' || fail "the arms faulted when regulation was stopped"
import json, sys
def lines(path):
    for l in open(path):
        try:
            yield json.loads(l)
        except ValueError:
            pass   # a line being written
ev = list(lines(sys.argv[1]))
t = int(sys.argv[2]); seen = []
for e in ev:
    if e["kind"] == "status" and e["wall_ns"] > t and (not seen or seen[-1][1] != e["phase"]):
        seen.append((e["stamp_ns"] / 1e9, e["phase"]))
print("phases after the restart: " + ", ".join(f"t={s:.1f}s {p}" for s, p in seen))
# stopping regulation must never fault the arms: a moving command stream that breaks off
# without a stop faults them (CommandTimeout, TooManyLateCommands), and the task cannot go on
# when regulation is back. Checked from each stop command to 5 s after it; a fault elsewhere
# (e.g. a machine so loaded that the realtime plant stalls) is reported, not failed.
stops = [int(l.split()[1]) for l in open(sys.argv[3])]
faults = {}
for e in ev:
    m = e.get("mode") if e["kind"] == "arm" else None
    if isinstance(m, dict) and "fault" in m:
        faults.setdefault((e["arm"], m["fault"]), e)
bad = False
for (arm, code), e in sorted(faults.items(), key=lambda x: x[1]["wall_ns"]):
    near = [s for s in stops if s <= e["wall_ns"] <= s + 5_000_000_000]
    stream = code in ("command_timeout", "too_many_late_commands")
    bad |= bool(near) and stream
    print(f"arm fault: {arm} {code} at t={e['stamp_ns'] / 1e9:.2f}s"
          + (f", {(e['wall_ns'] - near[0]) / 1e6:.0f} ms after a stop of regulation" if near else ""))
assert not bad, "stopping regulation broke the arms' command stream (a fault)"
PY
check_report "$DOM_OUT/$DOM_RUN" "${DOM_TEST_REQUIRE_SUCCESS:-0}" || fail "realtime report"

# ---------------------------------------------------------------------------------------
step "4. router restart: every service reconnects"
"$dom" health alive --all --timeout-s 10 "${host_probe[@]}" >/dev/null 2>&1 || fail "not every service alive before the restart"
ids_before=$(for s in plant perception target planner transfer regulation actuation recorder dashboard; do
  docker inspect -f '{{.Name}} {{.RestartCount}} {{.State.StartedAt}}' "$(compose ps -q $s)"; done)
t_restart=$(now_ns)
compose restart -t 2 router >/dev/null 2>&1
t_router_started=$(now_ns)
router_up=""; all_up=""
for _ in $(seq 1 200); do
  if [[ -z $router_up ]] && "$dom" health alive router --timeout-s 0.2 "${host_probe[@]}" >/dev/null 2>&1; then
    router_up=$(now_ns)
  fi
  if [[ -n $router_up ]] && "$dom" health alive --all --timeout-s 0.2 "${host_probe[@]}" >/dev/null 2>&1; then
    all_up=$(now_ns); break
  fi
  sleep 0.1
done
[[ -n $router_up ]] || fail "the router did not come back"
[[ -n $all_up ]] || { "$dom" health alive --all --timeout-s 1 "${host_probe[@]}" || true; fail "not every service reconnected"; }
echo "reconnect: router restart command took $(( (t_router_started - t_restart) / 1000000 )) ms; router alive" \
     "$(( (router_up - t_restart) / 1000000 )) ms after it was issued; every service alive" \
     "$(( (all_up - router_up) / 1000000 )) ms after the router was" | tee "$DOM_OUT/reconnect.txt"
(( all_up - router_up <= 10000000000 )) || fail "reconnect took more than 10 s"
ids_after=$(for s in plant perception target planner transfer regulation actuation recorder dashboard; do
  docker inspect -f '{{.Name}} {{.RestartCount}} {{.State.StartedAt}}' "$(compose ps -q $s)"; done)
[[ "$ids_before" == "$ids_after" ]] || { diff <(echo "$ids_before") <(echo "$ids_after") || true; fail "service containers restarted instead of reconnecting"; }
echo "no service container restarted: they reconnected"
step "all checks passed"
