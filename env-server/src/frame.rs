//! Binary frames of the hot path (reset and step), byte by byte as in `docs/protocol.md`.
//!
//! Every frame is a 32-byte little-endian header followed by contiguous arrays:
//!
//! | offset | size | type | meaning |
//! |---|---|---|---|
//! | 0 | 4 | `[u8; 4]` | magic `b"SRFR"` |
//! | 4 | 2 | u16 | frame version ([`FRAME_VERSION`]) |
//! | 6 | 2 | u16 | kind ([`FrameKind`]) |
//! | 8 | 8 | u64 | batch handle |
//! | 16 | 4 | u32 | `num_envs` |
//! | 20 | 4 | u32 | count `a` (kind-specific) |
//! | 24 | 4 | u32 | count `b` (kind-specific) |
//! | 28 | 4 | u32 | count `c` (kind-specific) |
//!
//! Encoding and decoding are pure functions; decoding checks every length before it reads.

use softrod_core::env::{EnvNote, Seeds, StepBuffers};
use thiserror::Error;

/// The four bytes every frame starts with.
pub const FRAME_MAGIC: [u8; 4] = *b"SRFR";
/// Version of the frame layout; bumped with the key space version on any breaking change.
pub const FRAME_VERSION: u16 = 1;
/// Size of the common header in bytes.
pub const HEADER_LEN: usize = 32;
/// Largest element count any array of a frame may declare (guards the size arithmetic; 2^28 floats = 1 GiB).
pub const MAX_ELEMENTS: usize = 1 << 28;

/// What a frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum FrameKind {
    /// Client → server: reset a batch (`a` = seed mode, `b` = seed count, `c` = options JSON length).
    ResetRequest = 1,
    /// Client → server: step a batch (`a` = action size).
    StepRequest = 2,
    /// Server → client: the batch after a reset (`a` = obs size, `b` = info size, `c` = flags).
    ResetReply = 3,
    /// Server → client: the batch after a step (same layout as [`FrameKind::ResetReply`]).
    StepReply = 4,
}

impl FrameKind {
    /// The kind with wire value `v`, if any.
    pub fn from_u16(v: u16) -> Option<Self> {
        match v {
            1 => Some(Self::ResetRequest),
            2 => Some(Self::StepRequest),
            3 => Some(Self::ResetReply),
            4 => Some(Self::StepReply),
            _ => None,
        }
    }
}

/// Seed mode values of a reset request (header count `a`).
const SEED_MODE_NONE: u32 = 0;
const SEED_MODE_BASE: u32 = 1;
const SEED_MODE_PER_ENV: u32 = 2;
/// Reply flag bit (header count `c`): the final-observation section is present.
pub const FLAG_HAS_FINAL: u32 = 1;
/// Reply flag bit (header count `c`): a notes section (per-env failure reasons, JSON) ends the frame.
pub const FLAG_HAS_NOTES: u32 = 2;
/// Largest notes section a reply may declare (bytes).
pub const MAX_NOTES_BYTES: usize = 1 << 28;

/// Why a frame was rejected.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    /// Fewer bytes than the header.
    #[error("frame too short: {len} bytes, the header alone is {}", HEADER_LEN)]
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// The first four bytes are not [`FRAME_MAGIC`].
    #[error("bad magic {got:02x?}, expected {:02x?} (\"SRFR\")", FRAME_MAGIC)]
    BadMagic {
        /// The bytes found.
        got: [u8; 4],
    },
    /// A frame version this build does not speak.
    #[error("unsupported frame version {got}, this server speaks {}", FRAME_VERSION)]
    UnsupportedVersion {
        /// Version found.
        got: u16,
    },
    /// A kind value that is not defined.
    #[error("unknown frame kind {got}")]
    UnknownKind {
        /// Kind value found.
        got: u16,
    },
    /// A defined kind, but not the one this key expects.
    #[error("wrong frame kind {got:?}, expected {expected:?}")]
    WrongKind {
        /// The kind the receiver expects.
        expected: FrameKind,
        /// The kind found.
        got: FrameKind,
    },
    /// The total length does not match what the header declares.
    #[error("frame length {got} bytes, but its header declares {expected}")]
    LengthMismatch {
        /// Length computed from the header.
        expected: usize,
        /// Length received.
        got: usize,
    },
    /// Header counts that cannot be right (too large, inconsistent seed mode ...).
    #[error("invalid header: {0}")]
    InvalidHeader(String),
    /// The reset options are not UTF-8 JSON.
    #[error("reset options are not valid JSON: {0}")]
    BadOptions(String),
}

/// The common header, decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// What the frame carries.
    pub kind: FrameKind,
    /// Batch handle.
    pub handle: u64,
    /// Number of environments.
    pub num_envs: u32,
    /// Kind-specific count `a`.
    pub a: u32,
    /// Kind-specific count `b`.
    pub b: u32,
    /// Kind-specific count `c`.
    pub c: u32,
}

/// A decoded reset request.
#[derive(Debug, Clone, PartialEq)]
pub struct ResetRequest {
    /// Batch handle.
    pub handle: u64,
    /// Number of environments the client believes the batch has.
    pub num_envs: usize,
    /// Seeds for the reset.
    pub seeds: Seeds,
    /// Options (a JSON object, or an array with one object per environment), if any.
    pub options: Option<serde_json::Value>,
}

/// A decoded step request.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRequest {
    /// Batch handle.
    pub handle: u64,
    /// Number of environments the client believes the batch has.
    pub num_envs: usize,
    /// Elements per action.
    pub action_size: usize,
    /// Actions, `num_envs × action_size`, row-major.
    pub actions: Vec<f32>,
}

/// A decoded reset or step reply (the client's view; the server encodes straight from [`StepBuffers`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BatchReply {
    /// [`FrameKind::ResetReply`] or [`FrameKind::StepReply`].
    pub kind: FrameKind,
    /// Batch handle.
    pub handle: u64,
    /// Number of environments.
    pub num_envs: usize,
    /// Observation size per environment.
    pub obs_size: usize,
    /// Info size per environment.
    pub info_size: usize,
    /// The buffers; the `final_*`/`has_final` vectors are empty when the frame has no final section.
    pub buffers: StepBuffers,
    /// Per-environment events (failure reasons); empty when the frame has no notes section.
    pub notes: Vec<EnvNote>,
}

fn put_header(out: &mut Vec<u8>, h: &Header) {
    out.extend_from_slice(&FRAME_MAGIC);
    out.extend_from_slice(&FRAME_VERSION.to_le_bytes());
    out.extend_from_slice(&(h.kind as u16).to_le_bytes());
    out.extend_from_slice(&h.handle.to_le_bytes());
    out.extend_from_slice(&h.num_envs.to_le_bytes());
    out.extend_from_slice(&h.a.to_le_bytes());
    out.extend_from_slice(&h.b.to_le_bytes());
    out.extend_from_slice(&h.c.to_le_bytes());
}

fn u16_at(b: &[u8], off: usize) -> u16 {
    u16::from_le_bytes([b[off], b[off + 1]])
}

fn u32_at(b: &[u8], off: usize) -> u32 {
    u32::from_le_bytes([b[off], b[off + 1], b[off + 2], b[off + 3]])
}

fn u64_at(b: &[u8], off: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[off..off + 8]);
    u64::from_le_bytes(a)
}

/// Decodes and checks the common header (magic, version, kind) of `bytes`.
pub fn decode_header(bytes: &[u8]) -> Result<Header, FrameError> {
    if bytes.len() < HEADER_LEN {
        return Err(FrameError::TooShort { len: bytes.len() });
    }
    let magic = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if magic != FRAME_MAGIC {
        return Err(FrameError::BadMagic { got: magic });
    }
    let version = u16_at(bytes, 4);
    if version != FRAME_VERSION {
        return Err(FrameError::UnsupportedVersion { got: version });
    }
    let kind_raw = u16_at(bytes, 6);
    let kind = FrameKind::from_u16(kind_raw).ok_or(FrameError::UnknownKind { got: kind_raw })?;
    Ok(Header {
        kind,
        handle: u64_at(bytes, 8),
        num_envs: u32_at(bytes, 16),
        a: u32_at(bytes, 20),
        b: u32_at(bytes, 24),
        c: u32_at(bytes, 28),
    })
}

/// The batch handle of a request frame, read from the header alone (so the batch can be looked up before
/// the body is decoded).
pub fn peek_handle(bytes: &[u8]) -> Result<u64, FrameError> {
    decode_header(bytes).map(|h| h.handle)
}

fn expect_kind(h: &Header, expected: FrameKind) -> Result<(), FrameError> {
    if h.kind != expected {
        return Err(FrameError::WrongKind {
            expected,
            got: h.kind,
        });
    }
    Ok(())
}

/// `x * y`, refused when the product passes [`MAX_ELEMENTS`].
fn elements(x: u32, y: u32, what: &str) -> Result<usize, FrameError> {
    let n = (x as usize)
        .checked_mul(y as usize)
        .filter(|&n| n <= MAX_ELEMENTS);
    n.ok_or_else(|| {
        FrameError::InvalidHeader(format!("{what}: {x} × {y} elements is more than {MAX_ELEMENTS}"))
    })
}

fn expect_len(bytes: &[u8], expected: usize) -> Result<(), FrameError> {
    if bytes.len() != expected {
        return Err(FrameError::LengthMismatch {
            expected,
            got: bytes.len(),
        });
    }
    Ok(())
}

fn read_f32s(bytes: &[u8], off: usize, n: usize) -> Vec<f32> {
    bytes[off..off + 4 * n]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

fn read_f64s(bytes: &[u8], off: usize, n: usize) -> Vec<f64> {
    bytes[off..off + 8 * n]
        .chunks_exact(8)
        .map(|c| {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            f64::from_le_bytes(a)
        })
        .collect()
}

fn put_f32s(out: &mut Vec<u8>, xs: &[f32]) {
    for x in xs {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_f64s(out: &mut Vec<u8>, xs: &[f64]) {
    for x in xs {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn count_u32(n: usize, what: &str) -> Result<u32, FrameError> {
    u32::try_from(n).map_err(|_| FrameError::InvalidHeader(format!("{what} {n} does not fit in u32")))
}

/// Encodes a reset request. Body: seeds `u64[b]`, then the options as UTF-8 JSON (`c` bytes).
pub fn encode_reset_request(
    handle: u64,
    num_envs: usize,
    seeds: &Seeds,
    options: Option<&serde_json::Value>,
) -> Result<Vec<u8>, FrameError> {
    let (mode, seed_list): (u32, &[u64]) = match seeds {
        Seeds::None => (SEED_MODE_NONE, &[]),
        Seeds::Base(s) => (SEED_MODE_BASE, std::slice::from_ref(s)),
        Seeds::PerEnv(v) => (SEED_MODE_PER_ENV, v.as_slice()),
    };
    let opts = match options {
        Some(v) => serde_json::to_vec(v).map_err(|e| FrameError::BadOptions(e.to_string()))?,
        None => Vec::new(),
    };
    let header = Header {
        kind: FrameKind::ResetRequest,
        handle,
        num_envs: count_u32(num_envs, "num_envs")?,
        a: mode,
        b: count_u32(seed_list.len(), "seed count")?,
        c: count_u32(opts.len(), "options length")?,
    };
    let mut out = Vec::with_capacity(HEADER_LEN + 8 * seed_list.len() + opts.len());
    put_header(&mut out, &header);
    for s in seed_list {
        out.extend_from_slice(&s.to_le_bytes());
    }
    out.extend_from_slice(&opts);
    Ok(out)
}

/// Decodes a reset request, checking the seed mode against the seed count and `num_envs`.
pub fn decode_reset_request(bytes: &[u8]) -> Result<ResetRequest, FrameError> {
    let h = decode_header(bytes)?;
    expect_kind(&h, FrameKind::ResetRequest)?;
    let n_seeds = elements(h.b, 1, "seed count")?;
    let opt_len = elements(h.c, 1, "options length")?;
    expect_len(bytes, HEADER_LEN + 8 * n_seeds + opt_len)?;
    let seeds = match (h.a, n_seeds) {
        (SEED_MODE_NONE, 0) => Seeds::None,
        (SEED_MODE_BASE, 1) => Seeds::Base(u64_at(bytes, HEADER_LEN)),
        (SEED_MODE_PER_ENV, n) if n == h.num_envs as usize => {
            Seeds::PerEnv((0..n).map(|i| u64_at(bytes, HEADER_LEN + 8 * i)).collect())
        }
        (mode, n) => {
            return Err(FrameError::InvalidHeader(format!(
            "seed mode {mode} with {n} seeds for {} envs (mode 0 takes 0 seeds, 1 takes 1, 2 takes num_envs)",
            h.num_envs
        )))
        }
    };
    let opt_bytes = &bytes[HEADER_LEN + 8 * n_seeds..];
    let options = if opt_bytes.is_empty() {
        None
    } else {
        Some(serde_json::from_slice(opt_bytes).map_err(|e| FrameError::BadOptions(e.to_string()))?)
    };
    Ok(ResetRequest {
        handle: h.handle,
        num_envs: h.num_envs as usize,
        seeds,
        options,
    })
}

/// Encodes a step request. Body: actions `f32[num_envs × action_size]`.
pub fn encode_step_request(
    handle: u64,
    num_envs: usize,
    action_size: usize,
    actions: &[f32],
) -> Result<Vec<u8>, FrameError> {
    if actions.len() != num_envs * action_size {
        return Err(FrameError::InvalidHeader(format!(
            "{} actions for {num_envs} envs × {action_size}",
            actions.len()
        )));
    }
    let header = Header {
        kind: FrameKind::StepRequest,
        handle,
        num_envs: count_u32(num_envs, "num_envs")?,
        a: count_u32(action_size, "action size")?,
        b: 0,
        c: 0,
    };
    let mut out = Vec::with_capacity(HEADER_LEN + 4 * actions.len());
    put_header(&mut out, &header);
    put_f32s(&mut out, actions);
    Ok(out)
}

/// Decodes a step request.
pub fn decode_step_request(bytes: &[u8]) -> Result<StepRequest, FrameError> {
    let h = decode_header(bytes)?;
    expect_kind(&h, FrameKind::StepRequest)?;
    if h.b != 0 || h.c != 0 {
        return Err(FrameError::InvalidHeader(format!(
            "step request counts b = {}, c = {} must be 0",
            h.b, h.c
        )));
    }
    let n = elements(h.num_envs, h.a, "actions")?;
    expect_len(bytes, HEADER_LEN + 4 * n)?;
    Ok(StepRequest {
        handle: h.handle,
        num_envs: h.num_envs as usize,
        action_size: h.a as usize,
        actions: read_f32s(bytes, HEADER_LEN, n),
    })
}

/// Bytes of a reply's body for `n` envs, `o` obs and `i` info entries, with or without the final section.
fn reply_body_len(n: usize, o: usize, i: usize, has_final: bool) -> usize {
    let base = 8 * n + 4 * n * o + 4 * n * i + 2 * n;
    if has_final {
        base + 4 * n * o + 4 * n * i + n
    } else {
        base
    }
}

/// Encodes a reset or step reply from a batch's buffers.
///
/// Body, in order (8-byte arrays first, so every array is aligned to its element size):
/// rewards `f64[n]`, obs `f32[n×o]`, info `f32[n×i]`, then, if flag [`FLAG_HAS_FINAL`]:
/// final_obs `f32[n×o]`, final_info `f32[n×i]`; then terminated `u8[n]`, truncated `u8[n]`, and
/// with the final section has_final `u8[n]`.
pub fn encode_reply(
    kind: FrameKind,
    handle: u64,
    obs_size: usize,
    info_size: usize,
    with_final: bool,
    buf: &StepBuffers,
) -> Result<Vec<u8>, FrameError> {
    if !matches!(kind, FrameKind::ResetReply | FrameKind::StepReply) {
        return Err(FrameError::InvalidHeader(format!("{kind:?} is not a reply kind")));
    }
    let n = buf.rewards.len();
    let sizes_ok = buf.obs.len() == n * obs_size
        && buf.info.len() == n * info_size
        && buf.terminated.len() == n
        && buf.truncated.len() == n
        && (!with_final
            || (buf.final_obs.len() == n * obs_size
                && buf.final_info.len() == n * info_size
                && buf.has_final.len() == n));
    if !sizes_ok {
        return Err(FrameError::InvalidHeader(format!(
            "buffers do not match {n} envs × (obs {obs_size}, info {info_size})"
        )));
    }
    let header = Header {
        kind,
        handle,
        num_envs: count_u32(n, "num_envs")?,
        a: count_u32(obs_size, "obs size")?,
        b: count_u32(info_size, "info size")?,
        c: if with_final { FLAG_HAS_FINAL } else { 0 },
    };
    let mut out = Vec::with_capacity(HEADER_LEN + reply_body_len(n, obs_size, info_size, with_final));
    put_header(&mut out, &header);
    put_f64s(&mut out, &buf.rewards);
    put_f32s(&mut out, &buf.obs);
    put_f32s(&mut out, &buf.info);
    if with_final {
        put_f32s(&mut out, &buf.final_obs);
        put_f32s(&mut out, &buf.final_info);
    }
    out.extend_from_slice(&buf.terminated);
    out.extend_from_slice(&buf.truncated);
    if with_final {
        out.extend_from_slice(&buf.has_final);
    }
    Ok(out)
}

/// Appends the notes section to an encoded reply (nothing when `notes` is empty): a `u32` byte length,
/// then the notes as a UTF-8 JSON array of `{"env", "code", "message"}`; sets [`FLAG_HAS_NOTES`].
pub fn append_notes(reply: &mut Vec<u8>, notes: &[EnvNote]) -> Result<(), FrameError> {
    if notes.is_empty() {
        return Ok(());
    }
    if reply.len() < HEADER_LEN {
        return Err(FrameError::TooShort { len: reply.len() });
    }
    let json = serde_json::to_vec(notes).map_err(|e| FrameError::InvalidHeader(e.to_string()))?;
    if json.len() > MAX_NOTES_BYTES {
        return Err(FrameError::InvalidHeader(format!(
            "notes of {} bytes, more than {MAX_NOTES_BYTES}",
            json.len()
        )));
    }
    let flags = u32_at(reply, 28) | FLAG_HAS_NOTES;
    reply[28..32].copy_from_slice(&flags.to_le_bytes());
    reply.extend_from_slice(&count_u32(json.len(), "notes length")?.to_le_bytes());
    reply.extend_from_slice(&json);
    Ok(())
}

/// The notes section at `off` to the end of `bytes` (length-prefixed JSON).
fn decode_notes(bytes: &[u8], off: usize) -> Result<Vec<EnvNote>, FrameError> {
    let rest = bytes.len().saturating_sub(off);
    if rest < 4 {
        return Err(FrameError::LengthMismatch {
            expected: off + 4,
            got: bytes.len(),
        });
    }
    let len = u32_at(bytes, off) as usize;
    expect_len(bytes, off + 4 + len)?;
    serde_json::from_slice(&bytes[off + 4..])
        .map_err(|e| FrameError::InvalidHeader(format!("notes section: {e}")))
}

/// Decodes a reset or step reply (what the Python client does with `numpy.frombuffer`).
pub fn decode_reply(bytes: &[u8]) -> Result<BatchReply, FrameError> {
    let h = decode_header(bytes)?;
    if !matches!(h.kind, FrameKind::ResetReply | FrameKind::StepReply) {
        return Err(FrameError::WrongKind {
            expected: FrameKind::StepReply,
            got: h.kind,
        });
    }
    if h.c & !(FLAG_HAS_FINAL | FLAG_HAS_NOTES) != 0 {
        return Err(FrameError::InvalidHeader(format!(
            "unknown reply flags {:#x}",
            h.c
        )));
    }
    let with_final = h.c & FLAG_HAS_FINAL != 0;
    let (n, o, i) = (h.num_envs as usize, h.a as usize, h.b as usize);
    elements(h.num_envs, h.a, "observations")?;
    elements(h.num_envs, h.b, "infos")?;
    let body_end = HEADER_LEN + reply_body_len(n, o, i, with_final);
    let notes = if h.c & FLAG_HAS_NOTES != 0 {
        decode_notes(bytes, body_end)?
    } else {
        expect_len(bytes, body_end)?;
        Vec::new()
    };
    let mut off = HEADER_LEN;
    let rewards = read_f64s(bytes, off, n);
    off += 8 * n;
    let obs = read_f32s(bytes, off, n * o);
    off += 4 * n * o;
    let info = read_f32s(bytes, off, n * i);
    off += 4 * n * i;
    let (mut final_obs, mut final_info) = (Vec::new(), Vec::new());
    if with_final {
        final_obs = read_f32s(bytes, off, n * o);
        off += 4 * n * o;
        final_info = read_f32s(bytes, off, n * i);
        off += 4 * n * i;
    }
    let terminated = bytes[off..off + n].to_vec();
    off += n;
    let truncated = bytes[off..off + n].to_vec();
    off += n;
    let has_final = if with_final {
        bytes[off..off + n].to_vec()
    } else {
        Vec::new()
    };
    Ok(BatchReply {
        kind: h.kind,
        handle: h.handle,
        num_envs: n,
        obs_size: o,
        info_size: i,
        buffers: StepBuffers {
            obs,
            rewards,
            terminated,
            truncated,
            info,
            final_obs,
            has_final,
            final_info,
        },
        notes,
    })
}

/// Parses a fixture file: hex digits, whitespace ignored, `#` starts a comment to the end of the line.
pub fn parse_hex_fixture(text: &str) -> Result<Vec<u8>, String> {
    let digits: String = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .flat_map(|l| l.chars().filter(|c| !c.is_whitespace()))
        .collect();
    if !digits.len().is_multiple_of(2) {
        return Err(format!("odd number of hex digits ({})", digits.len()));
    }
    (0..digits.len())
        .step_by(2)
        .map(|k| u8::from_str_radix(&digits[k..k + 2], 16).map_err(|e| format!("bad hex at digit {k}: {e}")))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample_buffers(n: usize, o: usize, i: usize) -> StepBuffers {
        StepBuffers {
            obs: (0..n * o).map(|k| k as f32 * 0.5 - 1.0).collect(),
            rewards: (0..n).map(|k| -(k as f64) - 0.25).collect(),
            terminated: (0..n).map(|k| (k % 2) as u8).collect(),
            truncated: (0..n).map(|k| (k % 3 == 0) as u8).collect(),
            info: (0..n * i).map(|k| k as f32 * 0.125).collect(),
            final_obs: (0..n * o).map(|k| k as f32 + 100.0).collect(),
            has_final: (0..n).map(|k| (k % 2) as u8).collect(),
            final_info: (0..n * i).map(|k| -(k as f32)).collect(),
        }
    }

    #[test] // Round trip must be bit-exact: the format copies IEEE-754 bytes.
    fn reply_round_trip_with_and_without_final() {
        for with_final in [false, true] {
            let buf = sample_buffers(3, 4, 2);
            let bytes = encode_reply(FrameKind::StepReply, 0xdead_beef, 4, 2, with_final, &buf).unwrap();
            assert_eq!(bytes.len(), HEADER_LEN + reply_body_len(3, 4, 2, with_final));
            let back = decode_reply(&bytes).unwrap();
            assert_eq!(back.handle, 0xdead_beef);
            assert_eq!((back.num_envs, back.obs_size, back.info_size), (3, 4, 2));
            let mut want = buf.clone();
            if !with_final {
                want.final_obs.clear();
                want.final_info.clear();
                want.has_final.clear();
            }
            assert_eq!(back.buffers, want);
        }
    }

    #[test] // A reply with notes round-trips them; a cut notes section or a wrong length is refused.
    fn notes_round_trip() {
        use softrod_core::env::NoteCode;
        let notes = vec![EnvNote {
            env: 2,
            code: NoteCode::Nonfinite,
            message: "at t = 0.1 s: singular".into(),
        }];
        let mut bytes = encode_reply(FrameKind::StepReply, 5, 4, 2, true, &sample_buffers(3, 4, 2)).unwrap();
        let plain = bytes.clone();
        append_notes(&mut bytes, &[]).unwrap();
        assert_eq!(bytes, plain, "no notes, no section");
        append_notes(&mut bytes, &notes).unwrap();
        let back = decode_reply(&bytes).unwrap();
        assert_eq!(back.notes, notes);
        assert_eq!(back.buffers, decode_reply(&plain).unwrap().buffers);
        assert!(matches!(
            decode_reply(&bytes[..bytes.len() - 1]),
            Err(FrameError::LengthMismatch { .. })
        ));
        let mut flagged = plain.clone();
        flagged[28] |= FLAG_HAS_NOTES as u8;
        assert!(decode_reply(&flagged).is_err(), "flag without a section");
    }

    #[test]
    fn step_request_round_trip() {
        let actions = vec![0.5, -1.0, 0.25, 1.0, 0.0, -0.75];
        let bytes = encode_step_request(7, 3, 2, &actions).unwrap();
        assert_eq!(bytes.len(), HEADER_LEN + 24);
        let r = decode_step_request(&bytes).unwrap();
        assert_eq!(
            r,
            StepRequest {
                handle: 7,
                num_envs: 3,
                action_size: 2,
                actions
            }
        );
    }

    #[test]
    fn reset_request_round_trip_all_seed_modes() {
        let opts = serde_json::json!({"x0": [0.1, 0.2]});
        for seeds in [Seeds::None, Seeds::Base(42), Seeds::PerEnv(vec![1, 2, 3])] {
            for options in [None, Some(&opts)] {
                let bytes = encode_reset_request(9, 3, &seeds, options).unwrap();
                let r = decode_reset_request(&bytes).unwrap();
                assert_eq!(r.seeds, seeds);
                assert_eq!(r.options.as_ref(), options);
                assert_eq!((r.handle, r.num_envs), (9, 3));
            }
        }
    }

    #[test]
    fn short_frame_rejected() {
        assert_eq!(decode_header(&[0u8; 31]), Err(FrameError::TooShort { len: 31 }));
    }

    #[test]
    fn bad_magic_rejected() {
        let mut b = encode_step_request(1, 1, 1, &[0.0]).unwrap();
        b[0] = b'X';
        assert!(matches!(
            decode_step_request(&b),
            Err(FrameError::BadMagic { .. })
        ));
    }

    #[test]
    fn wrong_version_rejected() {
        let mut b = encode_step_request(1, 1, 1, &[0.0]).unwrap();
        b[4..6].copy_from_slice(&2u16.to_le_bytes());
        assert_eq!(
            decode_step_request(&b),
            Err(FrameError::UnsupportedVersion { got: 2 })
        );
    }

    #[test]
    fn unknown_and_wrong_kind_rejected() {
        let mut b = encode_step_request(1, 1, 1, &[0.0]).unwrap();
        b[6..8].copy_from_slice(&9u16.to_le_bytes());
        assert_eq!(decode_step_request(&b), Err(FrameError::UnknownKind { got: 9 }));
        let r = encode_reset_request(1, 1, &Seeds::None, None).unwrap();
        assert_eq!(
            decode_step_request(&r),
            Err(FrameError::WrongKind {
                expected: FrameKind::StepRequest,
                got: FrameKind::ResetRequest
            })
        );
    }

    #[test]
    fn truncated_and_overlong_frames_rejected() {
        let b = encode_step_request(1, 2, 3, &[0.0; 6]).unwrap();
        let short = &b[..b.len() - 1];
        assert_eq!(
            decode_step_request(short),
            Err(FrameError::LengthMismatch {
                expected: b.len(),
                got: b.len() - 1
            })
        );
        let mut long = b.clone();
        long.push(0);
        assert_eq!(
            decode_step_request(&long),
            Err(FrameError::LengthMismatch {
                expected: b.len(),
                got: b.len() + 1
            })
        );
        let reply = encode_reply(FrameKind::ResetReply, 1, 4, 2, true, &sample_buffers(3, 4, 2)).unwrap();
        assert!(matches!(
            decode_reply(&reply[..reply.len() - 3]),
            Err(FrameError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn inconsistent_seed_mode_rejected() {
        let mut b = encode_reset_request(1, 3, &Seeds::Base(5), None).unwrap();
        b[20..24].copy_from_slice(&SEED_MODE_PER_ENV.to_le_bytes()); // per-env mode but 1 seed for 3 envs
        assert!(matches!(
            decode_reset_request(&b),
            Err(FrameError::InvalidHeader(_))
        ));
    }

    #[test]
    fn bad_options_json_rejected() {
        let mut b = encode_reset_request(1, 1, &Seeds::None, Some(&serde_json::json!({}))).unwrap();
        let last = b.len() - 1;
        b[last] = b'!'; // "{!" is not JSON
        assert!(matches!(decode_reset_request(&b), Err(FrameError::BadOptions(_))));
    }

    #[test]
    fn huge_counts_rejected_without_allocating() {
        let mut b = encode_step_request(1, 1, 1, &[0.0]).unwrap();
        b[16..20].copy_from_slice(&u32::MAX.to_le_bytes());
        b[20..24].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            decode_step_request(&b),
            Err(FrameError::InvalidHeader(_))
        ));
    }

    #[test]
    fn hex_fixture_parser_skips_comments() {
        assert_eq!(parse_hex_fixture("53 52 # magic\n46\t52\n"), Ok(b"SRFR".to_vec()));
        assert!(parse_hex_fixture("5").is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, .. ProptestConfig::default() })]
        // Fuzz: arbitrary bytes, or a valid frame with one byte changed / cut, never panic any decoder.
        #[test]
        fn decoders_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode_reset_request(&bytes);
            let _ = decode_step_request(&bytes);
            let _ = decode_reply(&bytes);
        }

        #[test]
        fn mutated_valid_frames_never_panic(pos in 0usize..96, val in any::<u8>(), cut in 0usize..96) {
            let frames = [
                encode_step_request(3, 2, 3, &[0.5; 6]).unwrap(),
                encode_reset_request(3, 2, &Seeds::PerEnv(vec![4, 5]), Some(&serde_json::json!({"a": 1}))).unwrap(),
                encode_reply(FrameKind::StepReply, 3, 2, 1, true, &sample_buffers(2, 2, 1)).unwrap(),
            ];
            for f in frames {
                let mut m = f.clone();
                let p = pos % m.len();
                m[p] = val;
                m.truncate(m.len() - cut.min(m.len()));
                let _ = decode_reset_request(&m);
                let _ = decode_step_request(&m);
                let _ = decode_reply(&m);
            }
        }
    }
}
