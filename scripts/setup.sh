#!/usr/bin/env bash
# Installs what softrod needs on a fresh Debian machine: the apt packages (OpenCV 4.6 + contrib for the
# camera tracker, clang for its bindings, openssl for the TLS test's certificates) and a Python venv with pinned packages (`.venv`, from
# `env-server/python/requirements.txt`, then the training extra `requirements-train.txt`: torch and
# stable-baselines3, ~2.8 GB, skipped with SOFTROD_SKIP_TRAIN=1). Idempotent: a second run only checks.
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
  train_req="$root/env-server/python/requirements-train.txt"
  if [ "${SOFTROD_SKIP_TRAIN:-0}" != "1" ] && [ -f "$train_req" ]; then
    train_stamp="$venv/.requirements-train.sha"
    train_want="$(cat "$req" "$train_req" | sha256sum | cut -d' ' -f1)"
    if [ "$(cat "$train_stamp" 2>/dev/null)" != "$train_want" ]; then
      echo "setup: installing the training extra (torch CPU use, stable-baselines3: ~2.8 GB; SOFTROD_SKIP_TRAIN=1 skips it)"
      "$venv/bin/pip" install -q --disable-pip-version-check -r "$train_req" -c "$req"
      echo "$train_want" > "$train_stamp"
    fi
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
