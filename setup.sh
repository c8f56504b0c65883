#!/usr/bin/env bash
# Create .venv (Python >= 3.12) and install the project with the pinned CPU set.
#   ./setup.sh          the project (train.py, eval.py)
#   ./setup.sh test     + pytest, ruff and the reference env (gymnasium-robotics)
# With an NVIDIA GPU (nvidia-smi answers) it adds JAX's CUDA 12 build of the pinned jax.
set -euo pipefail
cd "$(dirname "$0")"

find_python() {
  # Python 3.12 first (the GPU machine's), then any newer one.
  local c v p minor
  for minor in 12 13; do
    for c in "${PYTHON:-}" "python3.$minor" python3; do
      [ -n "$c" ] || continue
      if "$c" -c "import sys; sys.exit(sys.version_info[:2] != (3, $minor))" >/dev/null 2>&1; then
        command -v "$c"; return
      fi
    done
    if command -v pyenv >/dev/null 2>&1; then
      for v in $(pyenv versions --bare 2>/dev/null | grep -E "^3\.$minor(\.|$)" | sort -rV); do
        p="$(pyenv root)/versions/$v/bin/python3"
        if [ -x "$p" ]; then echo "$p"; return; fi
      done
    fi
  done
  echo "error: no Python 3.12 or 3.13 found; set PYTHON=/path/to/python3.12" >&2
  exit 1
}

if [ ! -x .venv/bin/python ]; then
  py=$(find_python)
  echo "creating .venv with $py ($("$py" --version))"
  "$py" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
extra=${1:-}
case "$extra" in
  ""|test|reference) ;;
  *) echo "usage: ./setup.sh [test|reference]" >&2; exit 2 ;;
esac
.venv/bin/python -m pip install -q -c constraints.txt -e ".${extra:+[$extra]}"
# Headless rendering (eval.py --video, its tests) needs EGL or OSMesa.
if [ "$extra" = test ] && ! ldconfig -p 2>/dev/null | grep -q -E 'libEGL\.so\.1|libOSMesa'; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing EGL for headless rendering (apt-get)"
    apt-get update -qq && apt-get install -y -qq libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
  else
    echo "warning: no EGL/OSMesa found; videos need: apt-get install libegl1 libgl1 libegl-mesa0" >&2
  fi
fi
if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
  jax_version=$(.venv/bin/python -c 'import jax; print(jax.__version__)')
  echo "NVIDIA GPU found: installing jax[cuda12]==$jax_version"
  .venv/bin/python -m pip install -q -c constraints.txt "jax[cuda12]==$jax_version"
fi
echo "installed: $(.venv/bin/python -c 'import jax, mujoco, flax; print("jax", jax.__version__, "on", jax.default_backend(), "| mujoco", mujoco.__version__, "| flax", flax.__version__)')"
