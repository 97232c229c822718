#!/usr/bin/env bash
# Installs the Debian packages DynaVIG needs that are missing. Idempotent; needs root (or sudo) only
# when something is missing. Usage: tools/setup.sh [core|all]   (default: all)
set -euo pipefail

core_packages=(cmake g++ make pkg-config libeigen3-dev doctest-dev)
all_packages=("${core_packages[@]}"
  libopencv-dev libsuitesparse-dev libbenchmark-dev libceres-dev libcli11-dev nlohmann-json3-dev
  g++-aarch64-linux-gnu qemu-user python3-onnx clang libclang-rt-14-dev)

case "${1:-all}" in
  core) wanted=("${core_packages[@]}") ;;
  all) wanted=("${all_packages[@]}") ;;
  *) echo "tools/setup.sh: unknown profile '$1' (expected core or all)" >&2; exit 2 ;;
esac

missing=()
for package in "${wanted[@]}"; do
  [[ $(dpkg-query -W -f='${Status}' "$package" 2>/dev/null) == "install ok installed" ]] || missing+=("$package")
done
if ((${#missing[@]} == 0)); then
  echo "setup: all ${#wanted[@]} Debian packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
as_root=()
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "setup: need root to install: ${missing[*]}" >&2; exit 1; }
  as_root=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -qq
"${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup: installed ${#missing[@]} packages"
