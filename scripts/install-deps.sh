#!/usr/bin/env bash
# Installs, with apt-get, exactly the Debian 12 packages facerig needs that are missing.
# Quiet when nothing is missing; safe to run any number of times.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev libglm-dev libopenmesh-dev libsvm-dev libtinygltf-dev nlohmann-json3-dev
  libnanoflann-dev libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev
  libglfw3-dev libimgui-dev libgl-dev libosmesa6-dev
  libgtest-dev libbenchmark-dev
  xvfb xauth libgl1-mesa-dri libglx-mesa0
)

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$p")
done
[[ ${#missing[@]} -eq 0 ]] && exit 0

echo "install-deps: installing ${missing[*]}" >&2
sudo=""
[[ $(id -u) -eq 0 ]] || sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
