#!/usr/bin/env bash
# The whole test suite: install, lint with ruff, run pytest. Exits non-zero on any failure.
# With arguments, they go to one pytest run as given (e.g. -m 'not slow', a file, -k NAME).
set -euo pipefail
cd "$(dirname "$0")/.."
# Debian packages the tests use: PortAudio for sounddevice, espeak-ng for spoken test audio.
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  missing=""
  for pkg in libportaudio2 espeak-ng; do
    dpkg -s "$pkg" >/dev/null 2>&1 || missing="$missing $pkg"
  done
  if [ -n "$missing" ]; then
    echo "installing Debian packages:$missing"
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing) \
      >/dev/null || echo "could not install$missing; the tests that need them are skipped"
  fi
fi
bash scripts/setup-venv.sh
.venv/bin/ruff check .
if [ "$#" -gt 0 ]; then
  .venv/bin/python -m pytest "$@"  # a developer's own selection, as given
else
  # The tests that keep wall-clock time (devices, processes, signals) run at the normal
  # priority, one at a time; the rest run on every core (pytest-xdist, each file's tests in one
  # worker so a module's fixture runs once) beside them at idle priority (SCHED_IDLE): those
  # get only the CPU time the realtime tests leave unused (they wait on clocks and processes
  # most of the time) and give a core back as soon as a realtime test wants it. Once the
  # realtime tests are done, the others go back to the normal priority. Without chrt (not
  # Linux) the two phases run one after the other.
  # The realtime phase collects only the files that mark a test realtime: importing the other
  # test modules would cost it 2 s of collection for no test.
  rc=0
  mapfile -t timed < <(grep -l 'mark\.realtime' tests/test_*.py)
  others=(.venv/bin/python -m pytest -q -m "not realtime" -n auto --dist loadfile)
  if chrt --idle 0 true 2>/dev/null; then
    report=$(mktemp)
    chrt --idle 0 "${others[@]}" >"$report" 2>&1 &
    pid=$!
    trap 'kill "$pid" 2>/dev/null || true; rm -f "$report"' EXIT  # Ctrl-C: not left running
    .venv/bin/python -m pytest -q -m realtime "${timed[@]}" || rc=$?
    # the normal priority again for the parallel phase's processes and their threads
    # (may be refused to a user without CAP_SYS_NICE: they then finish at idle priority)
    tree=("$pid")
    for ((i = 0; i < ${#tree[@]}; i++)); do
      mapfile -t -O "${#tree[@]}" tree < <(ps -o pid= --ppid "${tree[$i]}" 2>/dev/null | tr -d " ")
    done
    for p in "${tree[@]}"; do chrt --other -a -p 0 "$p" >/dev/null 2>&1 || true; done
    wait "$pid" || rc=$?
    trap - EXIT
    echo "the tests beside the realtime ones, at idle priority then normal:"
    cat "$report"
    rm -f "$report"
  else
    .venv/bin/python -m pytest -q -m realtime "${timed[@]}" || rc=$?
    "${others[@]}" || rc=$?
  fi
  exit "$rc"
fi
