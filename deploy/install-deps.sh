#!/usr/bin/env bash
# Installs ecove's build and run dependencies from Debian packages. Idempotent: a second run
# installs nothing and takes about a second. Needs root (or sudo) on Debian 12.
#
#   deploy/install-deps.sh            # what the build and the tests need
#   deploy/install-deps.sh --testlan  # also the test LAN's (deploy/testlan.sh, deploy/lan-scenario.sh):
#                                     # iptables, nfq_delay's libnetfilter-queue, sshd, faketime, ping
#   deploy/install-deps.sh --browser  # also the live view's tests (tests/web): headless chromium,
#                                     # chromium-driver and python3-selenium
set -euo pipefail
testlan=0
browser=0
for arg in "$@"; do
  case "$arg" in
    --testlan) testlan=1 ;;
    --browser) browser=1 ;;
    *) echo "deploy/install-deps.sh: unknown argument '$arg' (expected --testlan or --browser)" >&2; exit 2 ;;
  esac
done

packages=(
  build-essential cmake ccache pkg-config git ca-certificates
  libopenmesh-dev libglm-dev catch2 libcli11-dev nlohmann-json3-dev
  libcaf-dev libegl-dev libgl-dev libgles-dev libegl-mesa0 libgl1-mesa-dri libgbm-dev
  libsodium-dev libpng-dev zlib1g-dev liblz4-dev libtomlplusplus-dev libmeshoptimizer-dev
  libcivetweb-dev libturbojpeg0-dev
)
testlan_packages=(iptables iproute2 libnetfilter-queue-dev openssh-server openssh-client faketime iputils-ping python3)
browser_packages=(chromium chromium-driver python3-selenium python3 python3-pil) # pil: bench/web decodes JPEG for its PSNR
[ $testlan -eq 0 ] || packages+=("${testlan_packages[@]}")
[ $browser -eq 0 ] || packages+=("${browser_packages[@]}")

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
