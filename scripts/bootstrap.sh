#!/usr/bin/env bash
# Create .venv and install SureGrip Lab exactly as locked in requirements.lock, system packages
# included. Idempotent: `make` calls it whenever pyproject.toml, the lock or this script changes.
#
#   bash scripts/bootstrap.sh           the package and its locked dependencies (make demo)
#   bash scripts/bootstrap.sh --test    also what the tests need from Debian (make test)
#
# The lock (hashes for every file, made by `make lock` with the Python of .python-version) is the
# only source of versions: a fresh clone on a new machine gets exactly what CI got.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
LOCK=requirements.lock
WANT_PY=$(cat .python-version)

# System packages: pyrealsense2 needs libusb-1.0; weasyprint (PDF reports) needs pango and a font.
# The report tests also check the HTML in headless Chromium, the PDF with pdftotext and the LaTeX
# tables with pdflatex (booktabs); `make demo` needs none of those three.
need=()
ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0' || need+=(libusb-1.0-0)
ldconfig -p 2>/dev/null | grep -q 'libpango-1.0.so.0' || need+=(libpango-1.0-0 libpangoft2-1.0-0)
[ -e /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need+=(fonts-dejavu-core)
if [ "${1:-}" = "--test" ]; then
  command -v chromium >/dev/null || need+=(chromium)
  command -v pdftotext >/dev/null || need+=(poppler-utils)
  { command -v pdflatex >/dev/null && kpsewhich booktabs.sty >/dev/null 2>&1; } \
    || need+=(texlive-latex-base texlive-latex-recommended)
fi
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "bootstrap: installing system packages: ${need[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq && apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
  else
    echo "bootstrap: missing system packages: ${need[*]}" >&2
    echo "bootstrap: run: sudo apt-get install -y ${need[*]}" >&2
    exit 1
  fi
fi

have_py=$("$PY" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
if [ "$have_py" != "$WANT_PY" ]; then
  echo "bootstrap: $PY is Python $have_py, the lock was made for $WANT_PY (.python-version);" \
       "set PYTHON=python$WANT_PY" >&2
  exit 2
fi
if [ ! -x .venv/bin/python ]; then
  echo "bootstrap: creating .venv with $("$PY" --version)"
  "$PY" -m venv .venv
fi

# uv itself comes from the lock, by hash, through the venv's own pip; then uv makes the venv hold
# exactly the lock (removing anything else) and adds this package on top, editable. Bytecode is
# compiled at install (pip's default, not uv's): where PYTHONDONTWRITEBYTECODE is set (CI, containers)
# every labrun would otherwise compile matplotlib, pandas and weasyprint from source, ~2 s a command.
uv_req=$(mktemp)
trap 'rm -f "$uv_req"' EXIT
awk '/^uv==/{on=1} on{print} on && !/\\$/{exit}' "$LOCK" > "$uv_req"
.venv/bin/python -m pip install -q --isolated --disable-pip-version-check --no-deps --require-hashes -r "$uv_req"
export UV_PYTHON_DOWNLOADS=never UV_NO_PROGRESS=1
.venv/bin/uv pip sync -q --python .venv/bin/python --require-hashes --compile-bytecode "$LOCK"
.venv/bin/uv pip install -q --python .venv/bin/python --no-deps -e .
.venv/bin/python -m compileall -q -j 0 suregrip > /dev/null
touch .venv/.installed
echo "bootstrap: ready ($(.venv/bin/labrun --version), from $LOCK)"
