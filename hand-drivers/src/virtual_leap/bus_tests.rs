//! Tests of `bus` (kept apart so that the module file holds the code alone).

use super::*;
use crate::dynamixel::{Decoder, Packet};

fn run(bus: &mut VirtualLeapBus, request: &[u8]) -> Vec<Vec<u8>> {
    let mut d: Decoder = Decoder::new();
    d.push(request);
    let mut out = Vec::new();
    while let Some(r) = d.next_packet() {
        match r {
            Ok(Packet::Instruction(p)) => bus.handle(&p, &mut out),
            Ok(Packet::Status(_)) => {}
            Err(e) => bus.handle_decode_error(&e, &mut out),
        }
    }
    out.into_iter().map(|r| r.bytes).collect()
}

fn encode(f: impl FnOnce(&mut [u8]) -> usize) -> Vec<u8> {
    let mut buf = vec![0u8; 1024];
    let n = f(&mut buf);
    buf.truncate(n);
    buf
}

#[test]
fn ping_and_broadcast_ping() {
    let mut bus = VirtualLeapBus::new(&VirtualLeapConfig::default());
    let replies = run(&mut bus, &encode(|b| inst::ping::encode(b, 1).unwrap()));
    assert_eq!(
        replies,
        vec![vec![
            0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0xD8, 0x04, 0x34, 0x91, 0x53
        ]]
    );
    bus.faults.absent.insert(5);
    let replies = run(
        &mut bus,
        &encode(|b| inst::ping::encode_broadcast(b).unwrap()),
    );
    assert_eq!(replies.len(), 15);
    assert_eq!(replies[5][4], 6, "in ID order, 5 missing");
}

#[test]
fn torque_enable_write_is_acknowledged_like_the_reference() {
    let mut bus = VirtualLeapBus::new(&VirtualLeapConfig::default());
    let replies = run(
        &mut bus,
        &encode(|b| inst::write::encode(b, 0, 64, &[1]).unwrap()),
    );
    assert_eq!(
        replies,
        vec![vec![
            0xFF, 0xFF, 0xFD, 0x00, 0x00, 0x04, 0x00, 0x55, 0x00, 0xDA, 0x8C
        ]]
    );
    assert_eq!(bus.motor(0).unwrap().get(address::TORQUE_ENABLE), 1);
    // EEPROM now locked: access error.
    let replies = run(
        &mut bus,
        &encode(|b| inst::write::encode(b, 0, 11, &[5]).unwrap()),
    );
    assert_eq!(replies[0][8], 7);
}

#[test]
fn status_return_level_and_broadcast_rules() {
    let mut bus = VirtualLeapBus::new(&VirtualLeapConfig::default());
    assert!(
        run(
            &mut bus,
            &encode(|b| inst::write::encode(b, BROADCAST_ID, 65, &[1]).unwrap())
        )
        .is_empty()
    );
    assert!(bus.motors().iter().all(|m| m.get(address::LED) == 1));
    run(
        &mut bus,
        &encode(|b| inst::write::encode(b, 3, 68, &[1]).unwrap()),
    );
    assert!(
        run(
            &mut bus,
            &encode(|b| inst::write::encode(b, 3, 65, &[0]).unwrap())
        )
        .is_empty()
    );
    assert_eq!(
        run(
            &mut bus,
            &encode(|b| inst::read::encode(b, 3, 65, 1).unwrap())
        )
        .len(),
        1
    );
    run(
        &mut bus,
        &encode(|b| inst::write::encode(b, 3, 68, &[0]).unwrap()),
    );
    assert!(
        run(
            &mut bus,
            &encode(|b| inst::read::encode(b, 3, 65, 1).unwrap())
        )
        .is_empty()
    );
    assert_eq!(
        run(&mut bus, &encode(|b| inst::ping::encode(b, 3).unwrap())).len(),
        1
    );
}

#[test]
fn fast_sync_read_is_one_combined_reply_or_nothing() {
    let mut bus = VirtualLeapBus::new(&VirtualLeapConfig::default());
    let ids: Vec<u8> = (0..16).collect();
    let replies = run(
        &mut bus,
        &encode(|b| inst::fast_sync_read::encode(b, 132, 4, &ids).unwrap()),
    );
    assert_eq!(replies.len(), 1);
    // prefix 7 + LEN, LEN = 1 + 16 x (4 + 4): the last block's CRC is the packet CRC.
    assert_eq!(replies[0].len(), 7 + 1 + 16 * 8);
    bus.faults.absent.insert(9);
    assert!(
        run(
            &mut bus,
            &encode(|b| inst::fast_sync_read::encode(b, 132, 4, &ids).unwrap())
        )
        .is_empty()
    );
    // Classic sync read stops at the missing motor.
    let replies = run(
        &mut bus,
        &encode(|b| inst::sync_read::encode(b, 132, 4, &ids).unwrap()),
    );
    assert_eq!(replies.len(), 9);
}

#[test]
fn wrong_baud_hears_nothing_and_bad_crc_gets_crc_error() {
    let mut bus = VirtualLeapBus::new(&VirtualLeapConfig::default());
    bus.set_line_baud(Some(1_000_000));
    assert!(run(&mut bus, &encode(|b| inst::ping::encode(b, 1).unwrap())).is_empty());
    bus.set_line_baud(Some(4_000_000));
    let mut ping = encode(|b| inst::ping::encode(b, 2).unwrap());
    *ping.last_mut().unwrap() ^= 1;
    let replies = run(&mut bus, &ping);
    assert_eq!(replies.len(), 1);
    assert_eq!(replies[0][8], 3, "CRC error status");
}

#[test]
fn overload_sets_alert_bit() {
    let mut bus = VirtualLeapBus::new(&VirtualLeapConfig::default());
    assert!(bus.inject_overload(4));
    let replies = run(
        &mut bus,
        &encode(|b| inst::read::encode(b, 4, 70, 1).unwrap()),
    );
    assert_eq!(replies[0][8], 0x80);
    assert_eq!(replies[0][9], 0x20);
    let replies = run(&mut bus, &encode(|b| inst::reboot::encode(b, 4).unwrap()));
    assert_eq!(replies.len(), 1);
    assert!(
        run(&mut bus, &encode(|b| inst::ping::encode(b, 4).unwrap())).is_empty(),
        "rebooting"
    );
    bus.step(0.05);
    let replies = run(
        &mut bus,
        &encode(|b| inst::read::encode(b, 4, 70, 1).unwrap()),
    );
    assert_eq!((replies[0][8], replies[0][9]), (0, 0));
}

#[test]
fn injected_reply_faults() {
    let mut bus = VirtualLeapBus::new(&VirtualLeapConfig::default());
    bus.faults.drop_next = 1;
    assert!(run(&mut bus, &encode(|b| inst::ping::encode(b, 1).unwrap())).is_empty());
    bus.faults.corrupt_next = 1;
    let bad = run(&mut bus, &encode(|b| inst::ping::encode(b, 1).unwrap()));
    let mut d: Decoder = Decoder::new();
    d.push(&bad[0]);
    assert!(matches!(
        d.next_packet(),
        Some(Err(DecodeError::Crc { id: 1, .. }))
    ));
    bus.faults.muted.insert(2);
    assert!(run(&mut bus, &encode(|b| inst::ping::encode(b, 2).unwrap())).is_empty());
    assert_eq!(bus.stats().dropped, 2);
}
