#!/usr/bin/env bash
# Installs ecove's build and run dependencies from Debian packages. Idempotent: a second run
# installs nothing and takes about a second. Needs root (or sudo) on Debian 12.
set -euo pipefail

packages=(
  build-essential cmake ccache pkg-config git ca-certificates
  libopenmesh-dev libglm-dev catch2 libcli11-dev nlohmann-json3-dev
  libcaf-dev libegl-dev libgl-dev libgles-dev libegl-mesa0 libgl1-mesa-dri libgbm-dev
  libsodium-dev libpng-dev liblz4-dev libtomlplusplus-dev libmeshoptimizer-dev
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "deploy/install-deps.sh: all ${#packages[@]} packages present"
  exit 0
fi

sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
echo "deploy/install-deps.sh: installing ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "deploy/install-deps.sh: done"
