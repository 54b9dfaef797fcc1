"""The wheel route of the README: maturin builds one wheel with the Python client and the softrod-server
binary (env-server/python/pyproject.toml); ``pip install`` of it into a fresh venv in a temporary folder
outside the repository (its dependencies from pip's cache or the registry) is all a user needs: there,
with no checkout, no cargo and no SOFTROD_* variable, ``gymnasium.make("softrod/GravComp-v1")`` starts the
wheel's own server and passes gymnasium's ``check_env``. An old server (another protocol) is refused with
``ProtocolMismatch``; a wheel whose binary is gone or not executable fails naming the path and the fix.

Builds with cargo's release profile in ``$CARGO_TARGET_DIR`` (incremental after the suite's build);
marked ``wheel`` (``-m 'not wheel'`` skips it)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE_DIR = ROOT / "env-server" / "python"
BUILD_TIMEOUT_S = 1800  # a cold cargo build on 2 busy cores; incremental builds take well under a minute
INSTALL_TIMEOUT_S = 600

pytestmark = pytest.mark.wheel

#: Run inside the wheel's venv: where the server comes from, check_env, and an old server's refusal.
CHECK = textwrap.dedent("""
    import json, sys
    import gymnasium, zenoh
    from gymnasium.utils.env_checker import check_env
    import softrod, softrod.server
    from softrod.server import free_loopback_endpoint

    env = gymnasium.make("softrod/GravComp-v1", connect=free_loopback_endpoint())
    check_env(env.unwrapped)
    env.close()
    [embedded] = softrod.server._embedded.values()

    # An old server: its info answers protocol 0 (a Zenoh peer speaking only that endpoint).
    old = free_loopback_endpoint()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", json.dumps([old]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    info = json.dumps({"protocol": 0, "server": "default", "version": "0.0.1"})
    q = session.declare_queryable("softrod/v1/default/info", lambda query: query.reply(query.key_expr, info))
    try:
        gymnasium.make("softrod/GravComp-v1", connect=old)
        mismatch = None
    except softrod.ProtocolMismatch as e:
        mismatch = str(e)
    q.undeclare()
    session.close()
    print(json.dumps({"package": softrod.__file__, "prefix": sys.prefix, "found": softrod.find_server_binary(),
                      "embedded": embedded.args[0], "mismatch": mismatch}))
""")

#: Run inside the wheel's venv after its binary was broken: the error of the embedded default.
BROKEN = textwrap.dedent("""
    import gymnasium, softrod
    from softrod.server import free_loopback_endpoint
    try:
        gymnasium.make("softrod/GravComp-v1", connect=free_loopback_endpoint())
    except OSError as e:
        print(type(e).__name__, e)
""")


def clean_env(venv: Path) -> dict[str, str]:
    """This process's environment without the checkout's traces: no SOFTROD_*, cargo, venv or PYTHONPATH."""
    drop = ("SOFTROD_", "CARGO", "VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")
    env = {k: v for k, v in os.environ.items() if not k.startswith(drop)}
    # Not activated: the wheel's scripts folder is not on PATH (the finder must not need it to be).
    env["PATH"] = os.pathsep.join(["/usr/local/bin", "/usr/bin", "/bin"])
    return env


def run(args, timeout, **kwargs) -> subprocess.CompletedProcess:
    proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout, **kwargs)
    assert proc.returncode == 0, f"{' '.join(map(str, args))} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    if shutil.which("cargo") is None:
        pytest.fail("building the wheel needs cargo on PATH", pytrace=False)
    out = tmp_path_factory.mktemp("wheelhouse")
    run([sys.executable, "-m", "maturin", "build", "--release", "--quiet", "--out", str(out)],
        BUILD_TIMEOUT_S, cwd=PACKAGE_DIR)
    [whl] = out.glob("softrod-*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A fresh venv outside the repository with the wheel installed by pip."""
    where = tmp_path_factory.mktemp("wheel-venv")
    assert ROOT not in where.parents
    run([sys.executable, "-m", "venv", str(where / "venv")], INSTALL_TIMEOUT_S)
    venv = where / "venv"
    run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--disable-pip-version-check", str(wheel)],
        INSTALL_TIMEOUT_S, cwd=where, env=clean_env(venv))
    return venv


def test_the_wheel_holds_the_package_and_the_server(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "softrod/py.typed" in names and "softrod/server.py" in names
    [binary] = [n for n in names if n.endswith(".data/scripts/softrod-server")]
    assert zipfile.ZipFile(wheel).getinfo(binary).file_size > 1_000_000


def test_installed_wheel_serves_check_env_with_its_own_server(venv):
    proc = run([str(venv / "bin" / "python"), "-c", CHECK], 300, cwd=venv.parent, env=clean_env(venv))
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    bundled = str((venv / "bin" / "softrod-server").resolve())
    assert got["found"] == bundled and got["embedded"] == bundled
    assert Path(got["package"]).is_relative_to(venv) and not Path(got["package"]).is_relative_to(ROOT)
    assert got["mismatch"] is not None, "an old server (protocol 0) was accepted"
    assert "protocol 0" in got["mismatch"] and "protocol 1" in got["mismatch"]


def test_a_broken_wheel_names_the_binary_and_the_fix(venv):
    binary = venv / "bin" / "softrod-server"
    binary.chmod(0o644)
    out = run([str(venv / "bin" / "python"), "-c", BROKEN], 120, cwd=venv.parent, env=clean_env(venv)).stdout
    assert out.startswith("PermissionError") and str(binary.resolve()) in out and "chmod +x" in out, out
    binary.unlink()
    out = run([str(venv / "bin" / "python"), "-c", BROKEN], 120, cwd=venv.parent, env=clean_env(venv)).stdout
    assert out.startswith("FileNotFoundError") and str(binary.resolve()) in out, out
    assert "pip install --force-reinstall softrod-0.1.0-" in out, out
