//! Tests of `decoder` (kept apart so that the module file holds the code alone).

use super::super::{Instruction, PacketWriter};
use super::*;
use proptest::prelude::*;

fn hex(s: &str) -> [u8; 64] {
    let mut out = [0u8; 64];
    for (i, b) in s.split_whitespace().enumerate() {
        out[i] = u8::from_str_radix(b, 16).unwrap();
    }
    out
}

#[test]
fn decodes_status_reply_split_anywhere() {
    let bytes = [
        0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0xD8, 0x04, 0x34, 0x91, 0x53,
    ];
    for split in 0..bytes.len() {
        let mut d: Decoder<64> = Decoder::new();
        d.push(&bytes[..split]);
        if split < bytes.len() {
            assert!(d.next_packet().is_none(), "split {split}");
        }
        d.push(&bytes[split..]);
        match d.next_packet() {
            Some(Ok(Packet::Status(s))) => {
                assert_eq!(s.id, 1);
                assert!(s.error.is_ok());
                assert_eq!(s.params, &[0xD8, 0x04, 0x34]);
            }
            other => panic!("split {split}: {other:?}"),
        }
        assert!(d.next_packet().is_none());
    }
}

#[test]
fn resynchronises_after_garbage_and_bad_crc() {
    let good = hex("FF FF FD 00 01 03 00 01 19 4E");
    let mut d: Decoder<64> = Decoder::new();
    d.push(&[0x12, 0xFF, 0x00, 0xFF, 0xFF]);
    // A corrupted copy, then a good one.
    let mut bad = good;
    bad[8] ^= 0x01;
    d.push(&bad[..10]);
    d.push(&good[..10]);
    assert!(matches!(
        d.next_packet(),
        Some(Err(DecodeError::Crc { id: 1, .. }))
    ));
    match d.next_packet() {
        Some(Ok(Packet::Instruction(p))) => {
            assert_eq!((p.id, p.instruction, p.params.len()), (1, 0x01, 0));
        }
        other => panic!("{other:?}"),
    }
    assert!(d.next_packet().is_none());
    assert!(d.skipped_bytes() >= 5);
}

#[test]
fn concatenated_packets() {
    let ping = hex("FF FF FD 00 01 03 00 01 19 4E");
    let mut d: Decoder<64> = Decoder::new();
    for _ in 0..3 {
        d.push(&ping[..10]);
    }
    for _ in 0..3 {
        assert!(matches!(d.next_packet(), Some(Ok(Packet::Instruction(_)))));
    }
    assert!(d.next_packet().is_none());
}

#[test]
fn impossible_length_is_reported_then_skipped() {
    let mut d: Decoder<64> = Decoder::new();
    d.push(&[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0xFF, 0xFF, 0x01]);
    assert!(matches!(
        d.next_packet(),
        Some(Err(DecodeError::BadLength { .. }))
    ));
    assert!(d.next_packet().is_none());
}

#[test]
fn truncated_packet_interrupted_by_header() {
    let ping = hex("FF FF FD 00 01 03 00 01 19 4E");
    let mut d: Decoder<64> = Decoder::new();
    // Header of a long packet whose body never arrives, then a complete ping.
    d.push(&[0xFF, 0xFF, 0xFD, 0x00, 0x02, 0x20, 0x00, 0x03]);
    d.push(&ping[..10]);
    assert!(matches!(
        d.next_packet(),
        Some(Err(DecodeError::BadLength { .. }))
    ));
    assert!(matches!(d.next_packet(), Some(Ok(Packet::Instruction(p))) if p.id == 1));
}

#[test]
fn stuffed_params_come_out_unstuffed() {
    let wire = hex("FF FF FD 00 01 0A 00 03 74 00 FF FF FD FD 00 21 E7");
    let mut d: Decoder<64> = Decoder::new();
    d.push(&wire[..17]);
    match d.next_packet() {
        Some(Ok(Packet::Instruction(p))) => {
            assert_eq!(p.params, &[0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00]);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn full_buffer_keeps_making_progress() {
    let mut d: Decoder<16> = Decoder::new();
    let junk = [0xAAu8; 40];
    let mut offset = 0;
    while offset < junk.len() {
        offset += d.push(&junk[offset..]);
        while d.next_packet().is_some() {}
    }
    assert_eq!(d.buffered(), 0);
}

proptest! {
    #[test]
    fn never_panics_on_arbitrary_bytes(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..80), 0..20)) {
        let mut d: Decoder<128> = Decoder::new();
        for chunk in &chunks {
            let mut offset = 0;
            while offset < chunk.len() {
                offset += d.push(&chunk[offset..]);
                while d.next_packet().is_some() {}
            }
        }
    }

    #[test]
    fn instruction_and_status_packets_round_trip(
        id in prop_oneof![0u8..=252, Just(0xFEu8)],
        code in prop::sample::select(&[0x01u8, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x10, 0x82, 0x83, 0x8A, 0x92, 0x93, 0x9A][..]),
        error in any::<u8>(),
        params in prop::collection::vec(any::<u8>(), 0..200),
    ) {
        let instruction = Instruction::from_code(code).unwrap();
        let mut wire = [0u8; 512];
        let mut w = PacketWriter::instruction(&mut wire, id, instruction).unwrap();
        w.extend(&params).unwrap();
        let n = w.finish().unwrap();
        let mut d: Decoder<512> = Decoder::new();
        d.push(&wire[..n]);
        match d.next_packet() {
            Some(Ok(Packet::Instruction(p))) => {
                prop_assert_eq!((p.id, p.instruction), (id, code));
                prop_assert_eq!(p.params, &params[..]);
            }
            other => prop_assert!(false, "{:?}", other),
        }
        let mut w = PacketWriter::status(&mut wire, id, error).unwrap();
        w.extend(&params).unwrap();
        let n = w.finish().unwrap();
        d.push(&wire[..n]);
        match d.next_packet() {
            Some(Ok(Packet::Status(s))) => {
                prop_assert_eq!((s.id, s.error.0), (id, error));
                prop_assert_eq!(s.params, &params[..]);
            }
            other => prop_assert!(false, "{:?}", other),
        }
        prop_assert!(d.next_packet().is_none());
    }

    #[test]
    fn finds_packets_between_garbage(
        id in 0u8..=252,
        params in prop::collection::vec(any::<u8>(), 0..60),
        garbage in prop::collection::vec(any::<u8>(), 0..30),
        split in 0usize..200,
    ) {
        let mut pkt = [0u8; 256];
        let mut w = PacketWriter::instruction(&mut pkt, id, Instruction::Write).unwrap();
        w.extend(&params).unwrap();
        let n = w.finish().unwrap();
        let mut stream = garbage.clone();
        stream.extend_from_slice(&pkt[..n]);
        let split = split.min(stream.len());
        let mut d: Decoder<256> = Decoder::new();
        let mut found = None;
        for part in [&stream[..split], &stream[split..]] {
            d.push(part);
            while let Some(r) = d.next_packet() {
                if let Ok(Packet::Instruction(p)) = r
                    && p.id == id
                    && p.instruction == 0x03
                    && p.params == &params[..]
                {
                    found = Some(());
                }
            }
        }
        prop_assert!(found.is_some());
    }
}
