#!/usr/bin/env bash
# Installs the Debian 12 packages staa needs to build and test, when missing:
#   libembree-dev      Embree 3.13.5 (the `embree` feature, on by default)
#   cmake, python-is-python3, g++   the OpenEXR reference library that the tests build
#                                   (openexr-sys dev-dependency)
#   openexr            exrheader/exrinfo/exrmaketiled: the OpenEXR reference tools, which
#                      tests/farm.rs reads crop headers and pixels back with
#   python3-venv       the virtual environment for openjd-cli
#   fonts-dejavu-core  the font of the plots staa bench draws
# and, from PyPI, openjd-cli (pinned with its dependencies in .ci/openjd-requirements.txt)
# in its own virtual environment ($STAA_OPENJD_VENV, default /opt/staa-openjd),
# linked as /usr/local/bin/openjd: tests/farm.rs runs the OpenJD job template with it.
# Runs apt-get / pip only when something is missing; uses sudo when not root. If PyPI
# cannot be reached the script fails (and so does CI): the farm test never skips.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

packages=(libembree-dev cmake python-is-python3 g++ openexr python3-venv fonts-dejavu-core)
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -ne 0 ]; then
    echo "installing: ${missing[*]}" >&2
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

openjd_version=$(sed -n 's/^openjd-cli==//p' "$here/openjd-requirements.txt")
want="Open Job Description CLI $openjd_version"
if [ "$(openjd --version 2>/dev/null || true)" != "$want" ]; then
    venv="${STAA_OPENJD_VENV:-/opt/staa-openjd}"
    echo "installing openjd-cli $openjd_version into $venv" >&2
    $SUDO python3 -m venv "$venv"
    $SUDO "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
        -r "$here/openjd-requirements.txt"
    $SUDO ln -sf "$venv/bin/openjd" /usr/local/bin/openjd
    hash -r
    got="$(openjd --version 2>/dev/null || true)"
    if [ "$got" != "$want" ]; then
        echo "error: after installing, \`openjd --version\` says \"$got\", not \"$want\";" \
            "another openjd earlier on PATH ($(command -v openjd || echo none)) shadows" \
            "/usr/local/bin/openjd" >&2
        exit 1
    fi
fi
