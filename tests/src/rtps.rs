//! Which DDS samples an Ethernet frame carries: the link emulator reads each frame's RTPS DATA and
//! DATA_FRAG submessages (writer GUID and sequence number), so a test can say of every sample whether the
//! link delivered it to a host, dropped it, or never carried it. Ethernet, IPv4 and UDP are read by
//! `etherparse`; the RTPS header and submessage walk (DDSI-RTPS 2.5, 8.3.3 and 9.4.5.3) are read here.

use etherparse::{NetSlice, SlicedPacket, TransportSlice};

/// A DDS writer's GUID: the 12-byte participant prefix and the 4-byte entity id.
pub type Guid = [u8; 16];

const DATA: u8 = 0x15;
const DATA_FRAG: u8 = 0x16;
const INFO_SRC: u8 = 0x0c;

/// The (writer, sequence number) of every user-data sample in `frame` (builtin discovery writers left
/// out); empty for anything that is not an unfragmented IPv4 UDP datagram carrying RTPS.
pub fn samples(frame: &[u8]) -> Vec<(Guid, i64)> {
    // etherparse leaves the transport of an IP fragment unread, so a fragment has no samples here.
    match SlicedPacket::from_ethernet(frame).map(|p| (p.net, p.transport)) {
        Ok((Some(NetSlice::Ipv4(_)), Some(TransportSlice::Udp(udp)))) => rtps_samples(udp.payload()),
        _ => Vec::new(),
    }
}

/// The samples of one RTPS message.
pub fn rtps_samples(message: &[u8]) -> Vec<(Guid, i64)> {
    let mut out = Vec::new();
    if message.len() < 20 || &message[..4] != b"RTPS" {
        return out;
    }
    let mut prefix: [u8; 12] = message[8..20].try_into().expect("12 bytes");
    let mut at = 20;
    while at + 4 <= message.len() {
        let (id, flags) = (message[at], message[at + 1]);
        let little = flags & 1 == 1;
        let raw = [message[at + 2], message[at + 3]];
        let length = usize::from(if little { u16::from_le_bytes(raw) } else { u16::from_be_bytes(raw) });
        let body_start = at + 4;
        // Length 0 on a submessage other than PAD or INFO_TS: it runs to the end of the message.
        let body_end = if length == 0 { message.len() } else { (body_start + length).min(message.len()) };
        let body = &message[body_start..body_end];
        match id {
            DATA | DATA_FRAG if body.len() >= 20 => {
                let writer: [u8; 4] = body[8..12].try_into().expect("4 bytes");
                // Entity kinds 0xc0.. are the builtin (discovery) endpoints.
                if writer[3] & 0xc0 == 0 {
                    let mut guid = [0u8; 16];
                    guid[..12].copy_from_slice(&prefix);
                    guid[12..].copy_from_slice(&writer);
                    out.push((guid, sequence_number(&body[12..20], little)));
                }
            }
            INFO_SRC if body.len() >= 20 => prefix = body[8..20].try_into().expect("12 bytes"),
            _ => {}
        }
        if length == 0 {
            break;
        }
        at = body_end;
    }
    out
}

/// An RTPS SequenceNumber_t: a signed high word, then an unsigned low word.
fn sequence_number(bytes: &[u8], little: bool) -> i64 {
    let word = |b: &[u8]| -> [u8; 4] { b.try_into().expect("4 bytes") };
    let (high, low) = if little {
        (i32::from_le_bytes(word(&bytes[..4])), u32::from_le_bytes(word(&bytes[4..8])))
    } else {
        (i32::from_be_bytes(word(&bytes[..4])), u32::from_be_bytes(word(&bytes[4..8])))
    };
    (i64::from(high) << 32) | i64::from(low)
}

pub use aeris_ros::tap::guid_hex;

#[cfg(test)]
mod tests {
    use super::*;

    /// An RTPS message from participant `prefix`: an INFO_TS, then one DATA per (writer entity, sequence).
    fn message(prefix: [u8; 12], data: &[([u8; 4], i64)]) -> Vec<u8> {
        let mut m = b"RTPS\x02\x05\x01\x0f".to_vec();
        m.extend_from_slice(&prefix);
        m.extend_from_slice(&[0x09, 0x01, 8, 0, 1, 2, 3, 4, 5, 6, 7, 8]);
        for (writer, sn) in data {
            let mut body = vec![0, 0, 16, 0, 0, 0, 0, 0];
            body.extend_from_slice(writer);
            body.extend_from_slice(&((sn >> 32) as i32).to_le_bytes());
            body.extend_from_slice(&(*sn as u32).to_le_bytes());
            body.extend_from_slice(&[0, 1, 0, 0, 0xaa, 0xbb]);
            m.extend_from_slice(&[DATA, 0x05]);
            m.extend_from_slice(&(body.len() as u16).to_le_bytes());
            m.extend_from_slice(&body);
        }
        m
    }

    #[test]
    fn every_user_data_sample_of_a_message_is_found_and_builtin_ones_are_not() {
        let prefix = [7u8; 12];
        let m = message(prefix, &[([0, 0, 0x12, 0x03], 41), ([0, 1, 0, 0xc2], 9), ([0, 0, 0x13, 0x03], 1 << 33)]);
        let mut a = [7u8; 16];
        a[12..].copy_from_slice(&[0, 0, 0x12, 0x03]);
        let mut b = [7u8; 16];
        b[12..].copy_from_slice(&[0, 0, 0x13, 0x03]);
        assert_eq!(rtps_samples(&m), [(a, 41), (b, 1 << 33)]);
        assert_eq!(guid_hex(&a), "07070707070707070707070700001203");
    }

    #[test]
    fn a_frame_is_read_through_ethernet_ipv4_and_udp_and_anything_else_has_no_samples() {
        let payload = message([1u8; 12], &[([0, 0, 0x10, 0x03], 5)]);
        let builder = etherparse::PacketBuilder::ethernet2([1; 6], [2; 6])
            .ipv4([10, 78, 0, 1], [10, 78, 0, 2], 64)
            .udp(7411, 7412);
        let mut frame = Vec::new();
        builder.write(&mut frame, &payload).unwrap();
        assert_eq!(samples(&frame).len(), 1);
        assert!(samples(&frame[..30]).is_empty());
        assert!(samples(b"not a frame at all").is_empty());
        let mut cut = payload.clone();
        cut.truncate(30);
        assert!(rtps_samples(&cut).is_empty());
    }
}
