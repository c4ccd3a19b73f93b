#!/usr/bin/env bash
# Runs the whole pytest suite inside the workspace environment (env.sh).
# pytest's exit code 5 ("no tests collected") is a failure here: a suite that
# runs nothing proves nothing.
set -uo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$top"
# shellcheck disable=SC1091
source env.sh
python -m pytest "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
  echo "run-tests: pytest collected no tests" >&2
  exit 1
fi
exit "$rc"
