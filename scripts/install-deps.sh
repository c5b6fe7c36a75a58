#!/usr/bin/env bash
# Installs the Debian packages ffdrive needs, only those missing (idempotent).
# Usage: scripts/install-deps.sh
set -euo pipefail

packages=(
  build-essential cmake ninja-build
  ccache                   # make test builds the host tree twice (its clean-clone demo test)
  libeigen3-dev            # the only dependency of the target build
  libsimbody-dev           # host plant
  libcli11-dev             # the host programs' command lines (header-only)
  libgtest-dev libgmock-dev libbenchmark-dev
  liborocos-kdl-dev        # benchmark baseline
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib binutils-arm-none-eabi
  qemu-system-arm          # runs the firmware images
  user-mode-linux kmod iproute2 can-utils python3-can   # vcan inside UML
  clang clang-format libclang-rt-14-dev   # fuzzers, format check
  python3 python3-numpy python3-matplotlib   # plots of the report
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "deps: missing: ${missing[*]}"
if ! command -v apt-get >/dev/null 2>&1; then
  echo "deps: error: apt-get not found; install the packages above by hand (Debian 12 names)" >&2
  exit 1
fi
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    SUDO=sudo
  else
    echo "deps: error: not root and no passwordless sudo; run as root: apt-get install ${missing[*]}" >&2
    exit 1
  fi
else
  SUDO=
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "deps: installed ${#missing[@]} packages"
