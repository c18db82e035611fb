#!/usr/bin/env bash
# One entry point for setting up and using VDub Studio from a checkout.
#
#   scripts/dev.sh run [ARGS...]   set up if needed, then run `vdub-studio ARGS...`
#   scripts/dev.sh test [PYTEST ARGS...]   set up if needed, then run the test suite
#   scripts/dev.sh setup           only set up
#   scripts/dev.sh bundle          set up, build the desktop bundle (packaging/build.sh) and run its
#                                  smoke test (pytest -m bundle); heavy, so only when asked
#
# Set-up is idempotent and quick when nothing changed: Debian packages are
# installed only when missing, the virtual environment is rebuilt only when
# pyproject.toml changed, and the face model is fetched once into the cache.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VDUB_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3

SYSTEM_PACKAGES=(
  ffmpeg xvfb xauth espeak-ng libportaudio2 imagemagick pulseaudio libasound2-plugins
  libxcb-cursor0 libxcb-icccm4 libxcb-keysyms1 libxcb-image0 libxcb-render-util0
  libxkbcommon-x11-0 libxcb-xinerama0 libxcb-randr0 libxcb-shape0 libxcb-xfixes0 libxcb-xkb1
  libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libfontconfig1 libdbus-1-3
)

log() { printf '[vdub setup] %s\n' "$*" >&2; }

setup_system() {
  local missing=()
  for p in "${SYSTEM_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  log "installing Debian packages: ${missing[*]}"
  local SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

setup_python() {
  local stamp="$VENV/.vdub-stamp"
  local want
  want="$(sha256sum "$ROOT/pyproject.toml" | cut -d' ' -f1)"
  if [ -x "$VENV/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return 0
  fi
  log "creating the Python environment in $VENV"
  [ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
  "$VENV/bin/python" -m pip install -q -e "$ROOT[test]" 2>&1 | grep -v '^WARNING: Location' || true
  "$VENV/bin/python" -c "import vdub_studio, mediapipe, av, PySide6" || { log "python install failed"; exit 1; }
  echo "$want" > "$stamp"
}

setup_models() {
  "$VENV/bin/vdub-studio" models fetch --quiet
}

setup() {
  setup_system
  setup_python
  setup_models
}

cmd="${1:-run}"
[ $# -gt 0 ] && shift
case "$cmd" in
  setup) setup ;;
  run)
    setup
    exec "$VENV/bin/vdub-studio" "$@"
    ;;
  test)
    setup
    cd "$ROOT"
    "$VENV/bin/lint-imports" --no-cache
    exec "$VENV/bin/python" -m pytest "$@"
    ;;
  bundle)
    setup
    "$VENV/bin/python" -c "import PyInstaller" 2>/dev/null || "$VENV/bin/python" -m pip install -q -e "$ROOT[bundle]"
    "$ROOT/packaging/build.sh"
    cd "$ROOT"
    exec "$VENV/bin/python" -m pytest -m bundle --run-bundle tests/bundle "$@"
    ;;
  *) echo "usage: scripts/dev.sh {run [ARGS...]|test [PYTEST ARGS...]|setup|bundle}" >&2; exit 2 ;;
esac
