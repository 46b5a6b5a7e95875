#!/usr/bin/env bash
# Installs, with apt-get, exactly the Debian 12 packages facerig needs that are missing.
# Quiet when nothing is missing; safe to run any number of times. --lint adds clang-tidy.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libglm-dev libopenmesh-dev libsvm-dev libtinygltf-dev nlohmann-json3-dev
  libnanoflann-dev libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-calib3d-dev libdeflate-dev
  libglfw3-dev libimgui-dev libgl-dev libosmesa6-dev libgtk-3-dev
  libgtest-dev libbenchmark-dev
  xvfb xauth libgl1-mesa-dri libglx-mesa0
  locales
  blender python3-numpy
)

# make lint's clang-tidy only when asked for (install-deps.sh --lint): the tests do not need it.
[[ "${1:-}" == "--lint" ]] && packages+=(clang-tidy)

# Node.js runs the Khronos glTF validator in the tests; any node >= 16 will do.
command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1 || packages+=(nodejs npm)

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$p")
done
if [[ ${#missing[@]} -gt 0 ]]; then
  echo "install-deps: installing ${missing[*]}" >&2
  sudo=""
  [[ $(id -u) -eq 0 ]] || sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# The tests write and read every file in a comma-decimal locale: generate de_DE.UTF-8.
if ! locale -a 2>/dev/null | grep -qi '^de_DE\.utf-\?8$'; then
  echo "install-deps: generating the de_DE.UTF-8 locale (for the tests)" >&2
  sudo=""
  [[ $(id -u) -eq 0 ]] || sudo="sudo"
  $sudo sed -i 's/^# *de_DE.UTF-8 UTF-8/de_DE.UTF-8 UTF-8/' /etc/locale.gen
  grep -q '^de_DE.UTF-8 UTF-8' /etc/locale.gen || echo 'de_DE.UTF-8 UTF-8' | $sudo tee -a /etc/locale.gen >/dev/null
  $sudo locale-gen >/dev/null
fi

# Test tools from the npm registry, pinned by tools/package-lock.json.
here=$(cd "$(dirname "$0")/.." && pwd)
if [[ ! -f "$here/tools/node_modules/gltf-validator/package.json" ]]; then
  echo "install-deps: installing the glTF validator (npm ci in tools/)" >&2
  (cd "$here/tools" && npm ci --no-audit --no-fund --silent >/dev/null)
fi
