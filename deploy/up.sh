#!/usr/bin/env bash
# The distributed way to run a scenario: build the image, start router + plant + every
# service + recorder + dashboard + monitor as containers (deploy/docker-compose.yml), follow
# the run until the monitor writes its report.
#
#   deploy/up.sh                                   # narrow-passage, lockstep
#   DOM_SCENARIO=single-point DOM_CLOCK=realtime deploy/up.sh
#   deploy/up.sh --cargo                           # cargo build --release -p dom-cli first
#   deploy/up.sh --down                            # tear the stack down after the run
#
# The report and the recording land in deploy/out/<DOM_RUN>/ (report.json, report.svg,
# events.jsonl, recording.mcap); the dashboard is on http://127.0.0.1:8090/ while the stack
# is up. Stop it with: docker-compose -p dom -f deploy/docker-compose.yml down
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
down=0; cargo_flag=()
for a in "$@"; do
  case "$a" in
    --down) down=1 ;;
    --cargo) cargo_flag=(--cargo) ;;
    *) echo "unknown argument $a" >&2; exit 2 ;;
  esac
done
export DOM_SCENARIO="${DOM_SCENARIO:-narrow-passage}"
export DOM_CLOCK="${DOM_CLOCK:-lockstep}"
export DOM_RUN="${DOM_RUN:-$DOM_SCENARIO-$DOM_CLOCK}"
export DOM_OUT="${DOM_OUT:-$here/out}"
export DOM_UID="${DOM_UID:-$(id -u)}" DOM_GID="${DOM_GID:-$(id -g)}"
project="${DOM_PROJECT:-dom}"
compose() { docker-compose -p "$project" -f "$here/docker-compose.yml" "$@"; }

"$here/image/build.sh" "${cargo_flag[@]}"
mkdir -p "$DOM_OUT/$DOM_RUN"
rm -f "$DOM_OUT/$DOM_RUN"/{report.json,report.svg,events.jsonl,recording.mcap}
compose down --remove-orphans >/dev/null 2>&1 || true
compose up -d
echo "following the run of $DOM_SCENARIO ($DOM_CLOCK); dashboard http://127.0.0.1:${DOM_DASHBOARD_PORT:-8090}/"
compose logs -f --no-log-prefix monitor &
logs=$!
rc=$(docker wait "$(compose ps -q monitor)")
kill "$logs" 2>/dev/null || true
echo "monitor exited $rc (0: task succeeded, 1: it did not); report: $DOM_OUT/$DOM_RUN/report.json"
if [[ $down == 1 ]]; then
  compose stop -t 10 recorder >/dev/null 2>&1 || true   # finishes recording.mcap
  compose down --remove-orphans
else
  echo "the stack stays up: docker-compose -p $project -f $here/docker-compose.yml down"
fi
exit "$rc"
