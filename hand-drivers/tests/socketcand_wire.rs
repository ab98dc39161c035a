//! socketcand message formatting and parsing: exact strings from socketcand and
//! python-can 4.6.1 (hardware-protocols.md §5), round trips and never-panic properties.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Duration;

use hand_drivers::can::socketcand::wire::{
    Command, MAX_MESSAGE_LEN, MessageSplitter, ServerMessage, WireError, parse_command,
    parse_server_message, write_error, write_frame, write_send,
};
use hand_drivers::can::{CanFrame, ExtendedId, Frame, Id, StandardId};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

fn std_frame(id: u16, data: &[u8]) -> CanFrame {
    CanFrame::standard(id, data).unwrap()
}

fn ext_frame(id: u32, data: &[u8]) -> CanFrame {
    CanFrame::new(ExtendedId::new(id).unwrap(), data).unwrap()
}

fn formatted(frame: &CanFrame, ts: Duration) -> String {
    let mut s = String::new();
    write_frame(&mut s, frame, ts);
    s
}

fn send_text(frame: &CanFrame) -> String {
    let mut s = String::new();
    write_send(&mut s, frame);
    s
}

#[test]
fn frame_text_matches_socketcand() {
    let ts = Duration::new(1_700_000_000, 123_456_789);
    let f = std_frame(0x080, &[0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77]);
    assert_eq!(
        formatted(&f, ts),
        "< frame 080 1700000000.123456 0011223344556677 >"
    );
    assert_eq!(
        formatted(&std_frame(0x100, &[]), Duration::from_micros(1)),
        "< frame 100 0.000001  >",
        "DLC 0 leaves two spaces"
    );
    assert_eq!(
        formatted(&ext_frame(0x1ABC, &[0xDE, 0xAD]), ts),
        "< frame 00001ABC 1700000000.123456 DEAD >"
    );
}

#[test]
fn send_text_and_python_can_send_strings() {
    let f = std_frame(0x180, &[0x64, 0x00, 0x9C, 0xFF, 0x00, 0x00, 0xB0, 0x04]);
    assert_eq!(send_text(&f), "< send 180 8 64 00 9C FF 00 00 B0 04 >");
    assert_eq!(send_text(&std_frame(0x100, &[])), "< send 100 0 >");
    let rtr = CanFrame::remote_standard(0x200, 0).unwrap();
    assert_eq!(send_text(&rtr), "< sendrtr 200 0 >");
    // python-can 4.6.1: lowercase, no zero padding, DLC 0 with two spaces.
    let py = std_frame(0x180, &[0, 0, 0xF4, 1, 0xFF, 0xFF, 0x10, 0]);
    assert_eq!(
        parse_command("< send 180 8 0 0 f4 1 ff ff 10 0 >"),
        Ok(Command::Send(py))
    );
    assert_eq!(
        parse_command("< send 100 0  >"),
        Ok(Command::Send(std_frame(0x100, &[])))
    );
    assert_eq!(
        parse_command("< send 01234567 2 aB 1 >"),
        Ok(Command::Send(ext_frame(0x0123_4567, &[0xAB, 0x01])))
    );
    assert_eq!(
        parse_command("< sendrtr 084 8 >"),
        Ok(Command::Send(CanFrame::remote_standard(0x084, 8).unwrap()))
    );
}

#[test]
fn commands_and_their_errors() {
    assert_eq!(parse_command("< open can0 >"), Ok(Command::Open("can0")));
    assert_eq!(parse_command("<rawmode>"), Ok(Command::RawMode));
    assert_eq!(parse_command("< echo >"), Ok(Command::Echo));
    let bad = [
        ("< >", WireError::Empty),
        ("open can0", WireError::NotAMessage("open can0".into())),
        ("< bcmmode >", WireError::UnknownCommand("bcmmode".into())),
        ("< send 800 0 >", WireError::BadId("800".into())),
        ("< send 20000000 0 >", WireError::BadId("20000000".into())),
        ("< send 12x 0 >", WireError::BadId("12x".into())),
        ("< send 100 9 >", WireError::BadDlc("9".into())),
        ("< send 100 -1 >", WireError::BadDlc("-1".into())),
        (
            "< send 100 2 1 >",
            WireError::DlcMismatch { dlc: 2, bytes: 1 },
        ),
        (
            "< send 100 1 1 2 >",
            WireError::DlcMismatch { dlc: 1, bytes: 2 },
        ),
        ("< send 100 1 100 >", WireError::BadByte("100".into())),
        ("< send 100 1 g >", WireError::BadByte("g".into())),
    ];
    for (text, err) in bad {
        assert_eq!(parse_command(text), Err(err), "{text}");
    }
    assert!(matches!(
        parse_command("< open >"),
        Err(WireError::Arity { got: 0, .. })
    ));
    assert!(matches!(
        parse_command("< rawmode now >"),
        Err(WireError::Arity { got: 1, .. })
    ));
    assert!(matches!(
        parse_command("< sendrtr 100 >"),
        Err(WireError::Arity { got: 1, .. })
    ));
    assert!(matches!(
        parse_command("< send 100 >"),
        Err(WireError::Arity { got: 1, .. })
    ));
}

#[test]
fn server_messages() {
    assert_eq!(parse_server_message("< hi >"), Ok(ServerMessage::Hi));
    assert_eq!(parse_server_message("< ok >"), Ok(ServerMessage::Ok));
    assert_eq!(parse_server_message("< echo >"), Ok(ServerMessage::Echo));
    assert_eq!(
        parse_server_message("< error could not open bus >"),
        Ok(ServerMessage::Error("could not open bus"))
    );
    assert_eq!(
        parse_server_message("< fdframe 123 00 1.0 AA >"),
        Ok(ServerMessage::Other("fdframe 123 00 1.0 AA"))
    );
    assert_eq!(
        parse_server_message("< frame 100 12.5  >"),
        Ok(ServerMessage::Frame {
            frame: std_frame(0x100, &[]),
            timestamp: Duration::from_millis(12_500)
        })
    );
    for bad in [
        "< frame 100 1.0 ABC >",
        "< frame 100 1.0 11 22 >",
        "< frame 100 x.0 11 >",
        "< frame 100 >",
        "< frame 100 1.0 112233445566778899 >",
    ] {
        assert!(parse_server_message(bad).is_err(), "{bad}");
    }
}

#[test]
fn error_text_cannot_break_framing() {
    let mut s = String::new();
    write_error(&mut s, "bad <token> \u{7}");
    assert_eq!(s, "< error bad [token] ? >");
}

#[test]
fn splitter_handles_garbage_splits_and_overlong_input() {
    let mut sp = MessageSplitter::new();
    sp.push(b"junk< hi >< fr");
    assert_eq!(sp.next_message(), Some(Ok("< hi >".into())));
    assert_eq!(sp.next_message(), None);
    sp.push(b"ame 080 1.000000 01 >\n");
    assert_eq!(
        sp.next_message(),
        Some(Ok("< frame 080 1.000000 01 >".into()))
    );
    assert_eq!(sp.next_message(), None);
    sp.push(&[b'<'; MAX_MESSAGE_LEN + 1]);
    assert_eq!(sp.next_message(), Some(Err(WireError::TooLong)));
    sp.push(b"< \xff >< ok >");
    assert_eq!(sp.next_message(), Some(Err(WireError::NotText)));
    assert_eq!(sp.next_message(), Some(Ok("< ok >".into())));
}

fn any_frame() -> impl Strategy<Value = CanFrame> {
    let id = prop_oneof![
        (0u16..=0x7FF).prop_map(|i| Id::Standard(StandardId::new(i).unwrap())),
        (0u32..=0x1FFF_FFFF).prop_map(|i| Id::Extended(ExtendedId::new(i).unwrap())),
    ];
    (
        id,
        prop::collection::vec(any::<u8>(), 0..=8),
        any::<bool>(),
        0usize..=8,
    )
        .prop_map(|(id, data, remote, dlc)| {
            if remote {
                CanFrame::new_remote(id, dlc).unwrap()
            } else {
                CanFrame::new(id, &data).unwrap()
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 1000,
        rng_seed: RngSeed::Fixed(0x00C0_FFEE),
        ..ProptestConfig::default()
    })]

    #[test]
    fn parsers_never_panic(text in "\\PC{0,80}", structured in "< ?(send|sendrtr|frame|open|error|ok) [0-9A-Fa-fx. -]{0,40} ?>") {
        let _ = parse_command(&text);
        let _ = parse_server_message(&text);
        let _ = parse_command(&structured);
        let _ = parse_server_message(&structured);
    }

    #[test]
    fn splitter_never_panics(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..300), 0..8)) {
        let mut sp = MessageSplitter::new();
        for chunk in &chunks {
            sp.push(chunk);
            while let Some(message) = sp.next_message() {
                if let Ok(text) = message {
                    let _ = parse_command(&text);
                    let _ = parse_server_message(&text);
                }
            }
        }
    }

    #[test]
    fn send_round_trips(frame in any_frame()) {
        let text = send_text(&frame);
        prop_assert_eq!(parse_command(&text), Ok(Command::Send(frame)));
    }

    #[test]
    fn frame_round_trips_across_any_split(
        frames in prop::collection::vec((any_frame(), 0u64..10_000_000_000, 0u32..1_000_000), 1..6),
        cut in any::<prop::sample::Index>(),
    ) {
        let data: Vec<_> = frames.into_iter().filter(|(f, _, _)| !f.is_remote_frame()).collect();
        let text: String = data.iter().map(|(f, s, us)| formatted(f, Duration::new(*s, us * 1000))).collect();
        let at = cut.index(text.len() + 1);
        let mut sp = MessageSplitter::new();
        sp.push(&text.as_bytes()[..at]);
        let mut got = Vec::new();
        while let Some(m) = sp.next_message() { got.push(m.unwrap()); }
        sp.push(&text.as_bytes()[at..]);
        while let Some(m) = sp.next_message() { got.push(m.unwrap()); }
        prop_assert_eq!(got.len(), data.len());
        for (message, (frame, secs, micros)) in got.iter().zip(&data) {
            prop_assert_eq!(
                parse_server_message(message),
                Ok(ServerMessage::Frame { frame: *frame, timestamp: Duration::new(*secs, micros * 1000) })
            );
        }
    }
}
