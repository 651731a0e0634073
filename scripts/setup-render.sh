#!/usr/bin/env bash
# Optional: what `flapnav video` (and the environments' rgb_array rendering) need, on top of
# scripts/setup.sh. setup.sh does not call this script.
#   system (Debian/Ubuntu): Mesa's EGL with its software rasteriser (llvmpipe, no GPU or
#     display needed) and, as a fallback for MUJOCO_GL=osmesa, OSMesa;
#   Python: the `video` extra (imageio, imageio-ffmpeg, which ships its own ffmpeg).
# Run as root (or with sudo available). Safe to run again.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
packages=(libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libosmesa6)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
"$root/scripts/setup.sh"
.venv/bin/python -m pip install --quiet -e ".[video]"
MUJOCO_GL=egl .venv/bin/python -c "from flapnav.experiments.video import gl_backend; print('rendering with', gl_backend())"
