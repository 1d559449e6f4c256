#!/usr/bin/env bash
# Regenerate every reference file in crates/recede/tests/data/reference/ from scratch:
# creates reference/.venv if missing, installs the pinned requirements, writes the
# single-OCP cases and the seed closed loop, then re-checks every file with numpy.
# Usage: reference/regenerate.sh            (from anywhere)
#        reference/regenerate.sh --bench    (benchmark only, JSON on stdout)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
if [ "${1:-}" = "--bench" ]; then
    exec "$venv/bin/python" "$here/generate.py" --bench
fi
"$venv/bin/python" "$here/generate.py" --all "$@"
"$venv/bin/python" "$here/generate.py" --check "$@"
