#!/usr/bin/env bash
# Create .venv and install SureGrip Lab with everything it needs, system packages included.
# Idempotent: `make` calls it whenever pyproject.toml is newer than the last install.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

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

if [ ! -x .venv/bin/python ]; then
  echo "bootstrap: creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e '.[dev]'
touch .venv/.installed
echo "bootstrap: ready ($(.venv/bin/labrun --version))"
