#!/usr/bin/env bash
# Installs ecove's build and run dependencies from Debian packages. Idempotent: a second run
# installs nothing and takes about a second. Needs root (or sudo) on Debian 12.
#
#   deploy/install-deps.sh            # what the build and the tests need
#   deploy/install-deps.sh --testlan  # also the test LAN's (deploy/testlan.sh, deploy/lan-scenario.sh):
#                                     # iptables, nfq_delay's libnetfilter-queue, sshd, faketime, ping
set -euo pipefail
testlan=0
for arg in "$@"; do
  case "$arg" in
    --testlan) testlan=1 ;;
    *) echo "deploy/install-deps.sh: unknown argument '$arg' (expected --testlan)" >&2; exit 2 ;;
  esac
done

packages=(
  build-essential cmake ccache pkg-config git ca-certificates
  libopenmesh-dev libglm-dev catch2 libcli11-dev nlohmann-json3-dev
  libcaf-dev libegl-dev libgl-dev libgles-dev libegl-mesa0 libgl1-mesa-dri libgbm-dev
  libsodium-dev libpng-dev liblz4-dev libtomlplusplus-dev libmeshoptimizer-dev
)
testlan_packages=(iptables iproute2 libnetfilter-queue-dev openssh-server openssh-client faketime iputils-ping python3)
[ $testlan -eq 0 ] || packages+=("${testlan_packages[@]}")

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
