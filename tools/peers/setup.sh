#!/usr/bin/env bash
# Makes the peer harness's own venv (tools/peers/.venv): bayes_opt, Optuna's
# GPSampler (torch, greenlet), BoTorch, and this project's Python package.
# torch from PyPI is a multi-GB download; it is done once, here, and never in CI.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/.venv"
if [[ ! -x "$venv/bin/python" ]]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" install --quiet -r "$here/requirements.txt"
# This project's package, built from the clone (maturin, release).
PATH="$venv/bin:$PATH" "$venv/bin/pip" install --quiet --force-reinstall --no-deps "$here/../../python"
echo "peer venv ready: $venv"
