#!/usr/bin/env bash
# Build the desktop bundle: dist/vdub-studio/ (run dist/vdub-studio/vdub-studio) and
# dist/vdub-studio-VERSION-linux-x86_64.tar.gz. See docs/install.md.
#
#   packaging/build.sh            (or: scripts/dev.sh bundle)
#
# Needs the project's virtual environment with PyInstaller (pip install -e '.[bundle]') and the
# verified face model (vdub-studio models fetch). Heavy: about 11 minutes on a busy 2-core machine.
# PyInstaller's caches in build/ are kept between builds; VDUB_BUNDLE_CLEAN=1 clears them first.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VDUB_VENV:-$ROOT/.venv}"
PY="$VENV/bin/python"
DIST="${VDUB_DIST:-$ROOT/dist}"
WORK="${VDUB_BUILD_DIR:-$ROOT/build/pyinstaller}"
log() { printf '[vdub bundle] %s\n' "$*" >&2; }

[ -x "$PY" ] || { log "no virtual environment at $VENV (scripts/dev.sh setup)"; exit 2; }
"$PY" -c "import PyInstaller" 2>/dev/null || { log "PyInstaller is missing: $VENV/bin/pip install '.[bundle]'"; exit 2; }

export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"   # this checkout's vdub_studio, not another install
FACE_MODEL="$("$PY" -m vdub_studio models path 2>/dev/null || true)"
if [ -z "$FACE_MODEL" ] || [ ! -f "$FACE_MODEL" ]; then
  log "fetching the face model"
  "$PY" -m vdub_studio models fetch --quiet
  FACE_MODEL="$("$PY" -m vdub_studio models path)"
fi
VERSION="$("$PY" -c 'import vdub_studio; print(vdub_studio.__version__)')"
mkdir -p "$WORK"
COMMIT_FILE="$WORK/BUILD_COMMIT"
"$PY" -c 'from vdub_studio.pipeline.about import source_commit; print(source_commit())' > "$COMMIT_FILE"

# never replace a dist/vdub-studio/ that is not an earlier bundle
OUT="$DIST/vdub-studio"
if [ -e "$OUT" ] && [ ! -x "$OUT/vdub-studio" ]; then
  log "$OUT exists and is not a VDub Studio bundle; move it away"; exit 2
fi
log "building vdub-studio $VERSION ($(cat "$COMMIT_FILE")) into $OUT"
VDUB_BUNDLE_FACE_MODEL="$FACE_MODEL" VDUB_BUNDLE_COMMIT_FILE="$COMMIT_FILE" \
  "$PY" -m PyInstaller --noconfirm ${VDUB_BUNDLE_CLEAN:+--clean} --log-level WARN \
  --distpath "$DIST" --workpath "$WORK" "$ROOT/packaging/vdub-studio.spec"

TAR="$DIST/vdub-studio-$VERSION-linux-x86_64.tar.gz"
log "packing $TAR"
tar -C "$DIST" -czf "$TAR.part" vdub-studio && mv "$TAR.part" "$TAR"
du -sh "$OUT" "$TAR" >&2
