#!/usr/bin/env bash
# Installs the Debian 12 packages staa needs to build and test, when missing:
#   libembree-dev      Embree 3.13.5 (the `embree` feature, on by default)
#   cmake, python-is-python3, g++   the OpenEXR reference library that the tests build
#                                   (openexr-sys dev-dependency)
#   openexr            exrheader/exrinfo, handy for checking files by hand
# Runs apt-get only when something is missing; uses sudo when not root.
set -euo pipefail
packages=(libembree-dev cmake python-is-python3 g++ openexr)
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "installing: ${missing[*]}" >&2
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
