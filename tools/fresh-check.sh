#!/usr/bin/env bash
# A newcomer's first check on a busy machine: a fresh venv, then the README's two commands
# verbatim (its test line), with two CPU-bound processes running beside them the whole time.
# Prints what failed, pytest's summary line and the wall time; exits with the test command's status.
# Usage: bash tools/fresh-check.sh [PYTHON]   (default python3; it must be Python 3.11+)
#        BURNERS=0 bash tools/fresh-check.sh   (the idle check: no CPU-bound processes beside it)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
python="${1:-python3}"
work="$(mktemp -d)"
burners=()
cleanup() {
  for pid in "${burners[@]}"; do kill "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
trap "exit 130" INT
trap "exit 143" TERM
for _ in $(seq 1 "${BURNERS:-2}"); do  # two CPU-bound processes by default, as two other engineers' work
  "$python" -c "while True: pass" &
  burners+=("$!")
done
git -C "$root" archive HEAD | tar -x -C "$work"  # a fresh copy of the committed tree
cd "$work"
"$python" -m venv venv
# shellcheck disable=SC1091
. venv/bin/activate
start=$(date +%s)
set +e
python -m pip install ".[test]" > install.log 2>&1 && installed=$(date +%s) && python -m pytest > pytest.log 2>&1
status=$?
if [ -s pytest.log ]; then
  grep -E "^(FAILED|ERROR) " pytest.log || true  # pytest's short summary of what failed
  tail -n 1 pytest.log
  if [ "$status" -ne 0 ]; then  # the work folder goes at the exit: keep what says why
    kept="$(mktemp /tmp/fresh-check-pytest.XXXXXX.log)"
    cp pytest.log "$kept"
    echo "fresh-check: pytest's whole output is kept in $kept"
  fi
else
  tail -n 20 install.log
fi
set -e
end=$(date +%s)
echo "fresh-check: exit ${status}; ${#burners[@]} CPU-bound processes beside it; wall: install $(( ${installed:-$end} - start )) s, tests $(( end - ${installed:-$end} )) s;" \
  "load average at the end: $(uptime | sed 's/.*load average: //')"
exit "$status"
