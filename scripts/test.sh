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
  # The tests that keep wall-clock time (devices, processes, signals) run alone, so no other
  # test takes their CPU; then the rest run on every core (pytest-xdist), each file's tests in
  # one worker so a module's fixture runs once.
  # The realtime phase collects only the files that mark a test realtime: importing the other
  # test modules would cost it 2 s of collection for no test.
  rc=0
  mapfile -t timed < <(grep -l 'mark\.realtime' tests/test_*.py)
  .venv/bin/python -m pytest -q -m realtime "${timed[@]}" || rc=$?
  .venv/bin/python -m pytest -q -m "not realtime" -n auto --dist loadfile || rc=$?
  exit "$rc"
fi
