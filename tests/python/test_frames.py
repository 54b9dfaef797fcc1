"""The hex frame examples (tests/fixtures/frames/) decode in Python to the values their comments state;
cargo decodes the same files (env-server/tests/fixtures.rs). No server needed."""

import numpy as np
import pytest

from softrod import _frames
from conftest import FIXTURES

HANDLE = 0x0123456789ABCDEF


def fixture(name):
    return _frames.parse_hex_fixture((FIXTURES / name).read_text())


def test_step_request_fixture_matches_encoder():
    b = fixture("step_request.hex")
    assert _frames.encode_step(HANDLE, np.array([[0.5, -1.0], [0.25, 1.0]], dtype=np.float32)) == b


def test_reset_request_fixtures_match_encoder():
    b = fixture("reset_request_per_env_seeds.hex")
    assert _frames.encode_reset(HANDLE, 3, [7, 8, 9], None) == b
    b = fixture("reset_request_base_seed.hex")
    head = _frames.HEADER.unpack_from(b)
    assert head[4:] == (2, 1, 1, len(b) - 40)  # num_envs 2, base mode, 1 seed, options length
    assert b[32:40] == (42).to_bytes(8, "little")


def test_reply_fixtures_decode():
    r = _frames.decode_reply(fixture("reset_reply.hex"))
    assert (r.kind, r.handle) == (_frames.RESET_REPLY, HANDLE)
    np.testing.assert_array_equal(r.obs, [[0.5, -0.25], [1.0, 2.0]])
    assert r.final_obs is None and r.has_final is None
    r = _frames.decode_reply(fixture("step_reply_same_step.hex"))
    np.testing.assert_array_equal(r.rewards, [-0.5, 1.25])
    np.testing.assert_array_equal(r.obs, [[0, 0], [3, -3]])
    np.testing.assert_array_equal(r.info, [[7], [8]])
    np.testing.assert_array_equal(r.final_obs, [[1.5, -1.5], [0, 0]])
    np.testing.assert_array_equal(r.final_info, [[9], [0]])
    assert r.terminated.tolist() == [True, False] and r.truncated.tolist() == [False, False]
    assert r.has_final.tolist() == [True, False]
    assert r.obs.dtype == np.float32 and r.rewards.dtype == np.float64


@pytest.mark.parametrize("name, message", [
    ("bad_magic.hex", "bad magic"),
    ("bad_version.hex", "unsupported frame version 2"),
    ("unknown_kind.hex", "unknown frame kind 9"),
    ("short_header.hex", "too short"),
])
def test_malformed_fixtures_rejected(name, message):
    with pytest.raises(_frames.FrameError, match=message):
        _frames.decode_header(fixture(name))


def test_truncated_reply_rejected():
    b = fixture("step_reply_same_step.hex")
    with pytest.raises(_frames.FrameError, match="frame length"):
        _frames.decode_reply(b[:-1])
