//! The device side of Dynamixel protocol 2.0 framing: parse instruction packets, build status packets.
//!
//! dynamixel2 0.9.1 (the newest release) implements only the bus side, so the servo side is written here,
//! from the protocol 2.0 e-manual (<https://emanual.robotis.com/docs/en/dxl/protocol2/>): header
//! `FF FF FD 00`, id, length (LE, = instruction + parameters + CRC), instruction, parameters with byte
//! stuffing (`FF FF FD` → `FF FF FD FD`), CRC-16 (dynamixel2's own [`calculate_checksum`]).

use dynamixel2::checksum::calculate_checksum;

/// Header prefix of every packet.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// Instruction code of a status packet.
pub const STATUS: u8 = 0x55;

/// One instruction packet as received, parameters unstuffed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Instruction {
    /// Packet id (254 = broadcast).
    pub id: u8,
    /// Instruction code (0x01 ping, 0x02 read, ...).
    pub instruction: u8,
    /// Unstuffed parameters.
    pub params: Vec<u8>,
}

/// The outcome of looking for a packet at the front of a receive buffer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Parsed {
    /// More bytes are needed; nothing consumed.
    Incomplete,
    /// `n` leading bytes are not a packet start; drop them.
    Garbage(usize),
    /// A packet whose CRC does not match; drop `consumed` bytes.
    BadChecksum {
        /// Bytes to drop.
        consumed: usize,
        /// The packet id, so the addressed motor can answer with a CRC error.
        id: u8,
    },
    /// A valid packet, `consumed` bytes long.
    Packet {
        /// The packet.
        packet: Instruction,
        /// Bytes to drop.
        consumed: usize,
    },
}

/// Looks for one packet at the start of `buf`.
pub fn parse(buf: &[u8]) -> Parsed {
    if buf.is_empty() {
        return Parsed::Incomplete;
    }
    let start = (0..buf.len()).find(|&i| {
        let n = HEADER.len().min(buf.len() - i);
        buf[i..i + n] == HEADER[..n]
    });
    match start {
        None => return Parsed::Garbage(buf.len()),
        Some(0) => {}
        Some(i) => return Parsed::Garbage(i),
    }
    if buf.len() < 8 {
        return Parsed::Incomplete;
    }
    let length = usize::from(u16::from_le_bytes([buf[5], buf[6]]));
    if length < 3 {
        return Parsed::Garbage(1);
    }
    let total = 7 + length;
    if buf.len() < total {
        return Parsed::Incomplete;
    }
    let crc = u16::from_le_bytes([buf[total - 2], buf[total - 1]]);
    if crc != calculate_checksum(0, &buf[..total - 2]) {
        return Parsed::BadChecksum {
            consumed: total,
            id: buf[4],
        };
    }
    Parsed::Packet {
        packet: Instruction {
            id: buf[4],
            instruction: buf[7],
            params: unstuff(&buf[8..total - 2]),
        },
        consumed: total,
    }
}

/// A status packet from `id` with the error byte `error` and `params` (stuffed here).
pub fn status_packet(id: u8, error: u8, params: &[u8]) -> Vec<u8> {
    let body = stuff(params);
    let length = (body.len() + 4) as u16; // instruction + error + body + CRC
    let mut out = Vec::with_capacity(body.len() + 11);
    out.extend_from_slice(&HEADER);
    out.push(id);
    out.extend_from_slice(&length.to_le_bytes());
    out.push(STATUS);
    out.push(error);
    out.extend_from_slice(&body);
    let crc = calculate_checksum(0, &out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Byte stuffing: after every `FF FF FD`, insert `FD`.
pub fn stuff(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() + 4);
    for &b in data {
        out.push(b);
        if out.len() >= 3 && out[out.len() - 3..] == [0xFF, 0xFF, 0xFD] {
            out.push(0xFD);
        }
    }
    out
}

/// Removes byte stuffing: `FF FF FD FD` → `FF FF FD`.
pub fn unstuff(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len());
    let mut i = 0;
    while i < data.len() {
        out.push(data[i]);
        if i + 3 < data.len() && data[i..i + 4] == [0xFF, 0xFF, 0xFD, 0xFD] {
            out.extend_from_slice(&[0xFF, 0xFD]);
            i += 4;
        } else {
            i += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    // Protocol 2.0 e-manual, "Ping" example 1: the ping of ID 1, byte for byte.
    const PING_ID1: [u8; 10] = [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E];

    #[test]
    fn parses_the_e_manual_ping() {
        let mut buf = vec![0x00, 0x12];
        buf.extend_from_slice(&PING_ID1);
        assert_eq!(parse(&buf), Parsed::Garbage(2));
        assert_eq!(
            parse(&buf[2..]),
            Parsed::Packet {
                packet: Instruction {
                    id: 1,
                    instruction: 0x01,
                    params: vec![]
                },
                consumed: 10
            }
        );
        assert_eq!(parse(&PING_ID1[..7]), Parsed::Incomplete);
        assert_eq!(parse(&[]), Parsed::Incomplete);
        assert_eq!(parse(&[0x01, 0x02, 0xFF]), Parsed::Garbage(2));
        let mut bad = PING_ID1;
        bad[9] ^= 0xFF;
        assert_eq!(parse(&bad), Parsed::BadChecksum { consumed: 10, id: 1 });
    }

    #[test] // Protocol 2.0 e-manual, "Ping" example 1: ID 1 (XM430-W210) answers model 1030, firmware 0x26.
    fn builds_the_e_manual_ping_reply() {
        let p = status_packet(1, 0, &[0x06, 0x04, 0x26]);
        assert_eq!(
            p,
            vec![0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D]
        );
    }

    #[test]
    fn stuffing_round_trips() {
        let raw = [0x01, 0xFF, 0xFF, 0xFD, 0x02, 0xFF, 0xFF, 0xFD];
        let stuffed = stuff(&raw);
        assert_eq!(
            stuffed,
            vec![0x01, 0xFF, 0xFF, 0xFD, 0xFD, 0x02, 0xFF, 0xFF, 0xFD, 0xFD]
        );
        assert_eq!(unstuff(&stuffed), raw.to_vec());
    }

    proptest::proptest! {
        // Any parameter bytes (rich in FF/FD so the stuffing pattern occurs) survive stuffing, and a status
        // packet built from them parses back as one packet of the right length with the same bytes.
        #[test]
        fn stuffing_and_framing_round_trip(params in proptest::collection::vec(proptest::sample::select(vec![0x00u8, 0xFD, 0xFF, 0x55]), 0..64)) {
            let stuffed = stuff(&params);
            proptest::prop_assert_eq!(unstuff(&stuffed), params.clone());
            proptest::prop_assert!(stuffed.windows(4).all(|w| w[..3] != [0xFF, 0xFF, 0xFD] || w[3] == 0xFD));
            let packet = status_packet(7, 0, &params);
            match parse(&packet) {
                Parsed::Packet { packet: p, consumed } => {
                    proptest::prop_assert_eq!(consumed, packet.len());
                    proptest::prop_assert_eq!(p.id, 7);
                    proptest::prop_assert_eq!(p.instruction, STATUS);
                    // The error byte comes first in a status packet's body.
                    proptest::prop_assert_eq!(&p.params[1..], &params[..]);
                }
                other => proptest::prop_assert!(false, "{:?}", other),
            }
        }
    }
}
