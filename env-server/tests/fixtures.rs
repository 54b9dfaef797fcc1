//! The hex frame examples of docs/protocol.md (tests/fixtures/frames/) decode to the values their
//! comments state, and re-encode to the same bytes; the malformed ones fail with the named error.
//! pytest decodes the same files (tests/python/test_frames.py).

use std::path::PathBuf;

use softrod_core::env::Seeds;
use softrod_server::frame::{self, FrameError, FrameKind};

const HANDLE: u64 = 0x0123_4567_89ab_cdef;

fn fixture(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures/frames")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    frame::parse_hex_fixture(&text).unwrap()
}

#[test]
fn step_request_fixture() {
    let b = fixture("step_request.hex");
    let r = frame::decode_step_request(&b).unwrap();
    assert_eq!((r.handle, r.num_envs, r.action_size), (HANDLE, 2, 2));
    assert_eq!(r.actions, vec![0.5, -1.0, 0.25, 1.0]);
    assert_eq!(frame::encode_step_request(HANDLE, 2, 2, &r.actions).unwrap(), b);
}

#[test]
fn reset_request_fixtures() {
    let r = frame::decode_reset_request(&fixture("reset_request_base_seed.hex")).unwrap();
    assert_eq!((r.handle, r.num_envs, &r.seeds), (HANDLE, 2, &Seeds::Base(42)));
    assert_eq!(r.options, Some(serde_json::json!({"x0": [0.5, -0.5]})));
    let b = fixture("reset_request_per_env_seeds.hex");
    let r = frame::decode_reset_request(&b).unwrap();
    assert_eq!(
        (r.num_envs, &r.seeds, &r.options),
        (3, &Seeds::PerEnv(vec![7, 8, 9]), &None)
    );
    assert_eq!(frame::encode_reset_request(HANDLE, 3, &r.seeds, None).unwrap(), b);
}

#[test]
fn reply_fixtures() {
    let b = fixture("reset_reply.hex");
    let r = frame::decode_reply(&b).unwrap();
    assert_eq!(
        (r.kind, r.handle, r.num_envs, r.obs_size, r.info_size),
        (FrameKind::ResetReply, HANDLE, 2, 2, 1)
    );
    assert_eq!(r.buffers.obs, vec![0.5, -0.25, 1.0, 2.0]);
    assert!(r.buffers.has_final.is_empty());
    assert_eq!(
        frame::encode_reply(FrameKind::ResetReply, HANDLE, 2, 1, false, &r.buffers).unwrap(),
        b
    );

    let b = fixture("step_reply_same_step.hex");
    let r = frame::decode_reply(&b).unwrap();
    assert_eq!(r.kind, FrameKind::StepReply);
    let s = &r.buffers;
    assert_eq!(s.rewards, vec![-0.5, 1.25]);
    assert_eq!(s.obs, vec![0.0, 0.0, 3.0, -3.0]);
    assert_eq!(s.info, vec![7.0, 8.0]);
    assert_eq!(s.final_obs, vec![1.5, -1.5, 0.0, 0.0]);
    assert_eq!(s.final_info, vec![9.0, 0.0]);
    assert_eq!(
        (&s.terminated, &s.truncated, &s.has_final),
        (&vec![1, 0], &vec![0, 0], &vec![1, 0])
    );
    assert_eq!(
        frame::encode_reply(FrameKind::StepReply, HANDLE, 2, 1, true, s).unwrap(),
        b
    );
}

#[test]
fn malformed_fixtures_rejected() {
    let step = |name| frame::decode_step_request(&fixture(name));
    assert!(matches!(step("bad_magic.hex"), Err(FrameError::BadMagic { .. })));
    assert_eq!(
        step("bad_version.hex"),
        Err(FrameError::UnsupportedVersion { got: 2 })
    );
    assert_eq!(step("unknown_kind.hex"), Err(FrameError::UnknownKind { got: 9 }));
    assert_eq!(
        step("truncated_step.hex"),
        Err(FrameError::LengthMismatch {
            expected: 48,
            got: 47
        })
    );
    assert_eq!(step("short_header.hex"), Err(FrameError::TooShort { len: 16 }));
}
