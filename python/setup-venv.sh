#!/usr/bin/env bash
# Creates (or refreshes) a Python virtual environment for the `formation` package and prints the
# path of its python. Idempotent: a venv that exists is reused, installs that are there are kept.
#
#   python/setup-venv.sh [VENV_DIR]     # default: <repo>/target/py-venv
#
# Needs python3 (3.9 or newer; 3.10 or newer for mujoco's wheels) with the venv module; reaches PyPI
# for iceoryx2, pytest and pytest-xdist (the suite's tests run four at a time: each is mostly a
# realtime run's waiting) and mujoco (examples/mujoco, MuJoCo as the plant's model program).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
venv="${1:-$root/target/py-venv}"
python="${PYTHON:-python3}"

if ! command -v "$python" >/dev/null 2>&1; then
    echo "setup-venv: $python not found (set PYTHON=/path/to/python3)" >&2
    exit 1
fi
if [ ! -x "$venv/bin/python" ]; then
    mkdir -p "$(dirname "$venv")"
    "$python" -m venv "$venv" >&2
fi
py="$venv/bin/python"
pip=("$py" -m pip --disable-pip-version-check -q)
# Installed already at the right versions: nothing to download.
if ! "$py" - <<'PY' 2>/dev/null
import importlib.metadata as m, sys
ok = m.version("iceoryx2") == "0.10.0" and m.version("mujoco") == "4.0.0"
m.version("pytest")
m.version("pytest-xdist")
sys.exit(0 if ok else 1)
PY
then
    "${pip[@]}" install "iceoryx2==0.10.0" "mujoco==4.0.0" pytest pytest-xdist >&2
fi
# The package itself, editable (cheap when it is installed already).
if ! "$py" -c 'import formation, sys; sys.exit(0 if formation.__file__.startswith(sys.argv[1]) else 1)' "$here" 2>/dev/null; then
    "${pip[@]}" install --no-deps -e "$here" >&2
fi
echo "$py"
