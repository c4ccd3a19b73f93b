#!/usr/bin/env bash
# Runs the pytest suite inside the workspace environment (env.sh).
#
#   tools/run-tests.sh [PYTEST ARGS]                  once (what `make test` runs)
#   tools/run-tests.sh --count N [--busy] [PYTEST ARGS]
#       the stress mode a developer runs before stopping (docs/setup.md): the same
#       pytest run N times in a row, stopping at the first red one; --busy keeps one
#       core busy with another process meanwhile, as a loaded CI machine would. Each
#       run's output goes to .cache/stress/<start time>-<pid>/run-K.log (loops side by
#       side keep their own); the last line says K/N green.
#
# pytest's exit code 5 ("no tests collected") is a failure here: a suite that
# runs nothing proves nothing.
set -uo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
# shellcheck disable=SC1091
source env.sh

count=0
busy=0
while [ $# -gt 0 ]; do
  case "$1" in
    --count)
      if ! [[ "${2:-}" =~ ^[1-9][0-9]*$ ]]; then
        echo "run-tests: --count needs a positive whole number, got '${2:-}'" >&2
        exit 2
      fi
      count=$2
      shift 2
      ;;
    --busy)
      busy=1
      shift
      ;;
    *) break ;;
  esac
done

run_once() {
  python -m pytest "$@"
  local rc=$?
  if [ "$rc" -eq 5 ]; then
    echo "run-tests: pytest collected no tests" >&2
    return 1
  fi
  return "$rc"
}

if [ "$count" -eq 0 ]; then
  if [ "$busy" -eq 1 ]; then
    echo "run-tests: --busy goes with --count N" >&2
    exit 2
  fi
  run_once "$@"
  exit $?
fi

logs=.cache/stress/$(date +%Y%m%d-%H%M%S)-$$
mkdir -p "$logs"
hog=
if [ "$busy" -eq 1 ]; then
  python -c 'while True: pass' &
  hog=$!
  trap '[ -n "$hog" ] && kill "$hog" 2>/dev/null' EXIT
fi
start=$(date +%s)
for k in $(seq 1 "$count"); do
  t0=$(date +%s)
  run_once -q "$@" >"$logs/run-$k.log" 2>&1
  rc=$?
  summary=$(grep -E '(passed|failed|error)' "$logs/run-$k.log" | tail -1)
  echo "run-tests: run $k/$count: ${summary:-no summary} ($(($(date +%s) - t0)) s)"
  if [ "$rc" -ne 0 ]; then
    echo "run-tests: run $k of $count is red (its output: $logs/run-$k.log); $((k - 1))/$count green" >&2
    exit 1
  fi
done
echo "run-tests: $count/$count green in $(($(date +%s) - start)) s$([ "$busy" -eq 1 ] && echo ', one core kept busy'); logs in $logs/"
