#!/usr/bin/env bash
# Installs what softrod needs on a fresh Debian machine: the apt packages (OpenCV 4.6 + contrib for the
# camera tracker, clang for its bindings, openssl for the TLS test's certificates) and a Python venv with pinned packages (`.venv`, from
# `env-server/python/requirements.txt`). Idempotent: a second run only checks.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

apt_packages=(pkg-config clang libclang-dev libopencv-dev libopencv-contrib-dev openssl)
missing=()
for p in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing apt packages: ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

venv="$root/.venv"
req="$root/env-server/python/requirements.txt"
if [ -f "$req" ]; then
  stamp="$venv/.requirements.sha"
  want="$(sha256sum "$req" | cut -d' ' -f1)"
  if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    echo "setup: creating the Python venv at $venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check -r "$req"
    echo "$want" > "$stamp"
  fi
  # The softrod package itself, from the working tree: a .pth file puts env-server/python on the venv's
  # path (an editable `pip install -e` would run maturin, i.e. a cargo build, on every setup). The server
  # binary then comes from the checkout's build (softrod.find_server_binary); the wheel route bundles it.
  if "$venv/bin/pip" show -q softrod >/dev/null 2>&1; then
    "$venv/bin/pip" uninstall -q -y softrod >/dev/null  # an older editable or wheel install
  fi
  site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"
  echo "$root/env-server/python" > "$site/softrod-checkout.pth"
fi
