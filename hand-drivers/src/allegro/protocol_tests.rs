//! Tests of `protocol` (kept apart so that the module file holds the code alone).

extern crate std;
use super::*;
use crate::can::CanFrame;
use proptest::prelude::*;
use std::vec;

fn enc(m: Message) -> CanFrame {
    m.encode(0).unwrap()
}

#[test]
fn worked_frames_of_the_reference() {
    let f = enc(Message::SystemOn);
    assert_eq!(
        (f.raw_id(), f.dlc(), f.is_remote_frame()),
        (0x100, 0, false)
    );
    assert_eq!(enc(Message::SystemOff).raw_id(), 0x104);
    let f = enc(Message::SetPeriod {
        position_ms: 3,
        imu_ms: 0,
        temperature_ms: 0,
    });
    assert_eq!((f.raw_id(), f.data()), (0x204, &[3u8, 0, 0, 0, 0, 0][..]));
    let f = enc(Message::SetPeriod {
        position_ms: 3,
        imu_ms: 0,
        temperature_ms: 500,
    });
    assert_eq!(f.data(), &[0x03, 0x00, 0x00, 0x00, 0xF4, 0x01]);
    let f = enc(Message::SetTorque {
        finger: Finger(0),
        pwm: [100, -100, 0, 1200],
    });
    assert_eq!(
        (f.raw_id(), f.data()),
        (0x180, &[0x64, 0x00, 0x9C, 0xFF, 0x00, 0x00, 0xB0, 0x04][..])
    );
    let f = enc(Message::RequestHandInfo);
    assert_eq!((f.raw_id(), f.dlc(), f.is_remote_frame()), (0x200, 0, true));
    assert_eq!(enc(Message::RequestSerial).raw_id(), 0x220);
    let ids: [u32; 4] = core::array::from_fn(|f| {
        enc(Message::FingerPose {
            finger: Finger(f as u8),
            counts: [0; 4],
        })
        .raw_id()
    });
    assert_eq!(ids, [0x080, 0x084, 0x088, 0x08C]);
    let ids: [u32; 4] = core::array::from_fn(|f| {
        enc(Message::SetTorque {
            finger: Finger(f as u8),
            pwm: [0; 4],
        })
        .raw_id()
    });
    assert_eq!(ids, [0x180, 0x184, 0x188, 0x18C]);
    assert_eq!(
        enc(Message::Temperature {
            finger: Finger(3),
            celsius: [1, 2, 3, 4]
        })
        .raw_id(),
        0x0EC
    );
    assert_eq!(
        enc(Message::SetPose {
            finger: Finger(2),
            counts: [0; 4]
        })
        .raw_id(),
        0x388
    );
}

#[test]
fn device_bits_are_carried_and_ignored() {
    let f: CanFrame = Message::SystemOn.encode(2).unwrap();
    assert_eq!(f.raw_id(), 0x102);
    assert_eq!(decode(&f).unwrap(), (Message::SystemOn, 2));
}

#[test]
fn hand_info_and_serial_replies() {
    let f = CanFrame::standard(0x200, &[0x01, 0x04, 0x07, 0x02, 0x00, 35, 0x01]).unwrap();
    let (m, _) = decode(&f).unwrap();
    let Message::HandInfo(info) = m else {
        panic!("{m:?}")
    };
    assert_eq!(
        (info.hardware_version, info.firmware_version),
        (0x0401, 0x0207)
    );
    assert_eq!((info.hand_type, info.temperature_c), (HandType::Right, 35));
    assert!(info.status.servo_on() && !info.status.high_temperature());
    let f = CanFrame::standard(0x220, b"1234ABCD").unwrap();
    assert_eq!(decode(&f).unwrap().0, Message::Serial(*b"1234ABCD"));
}

#[test]
fn bad_frames_are_typed_errors() {
    let short = CanFrame::standard(0x080, &[1, 2, 3]).unwrap();
    assert!(matches!(
        decode(&short),
        Err(DecodeError::Length {
            message: 0x20,
            len: 3,
            ..
        })
    ));
    let unknown = CanFrame::standard(0x7FC, &[]).unwrap();
    assert!(matches!(
        decode(&unknown),
        Err(DecodeError::Unknown { message: 0x1FF, .. })
    ));
    let ext = CanFrame::new(embedded_can::ExtendedId::new(0x180).unwrap(), &[0; 8]).unwrap();
    assert!(matches!(decode(&ext), Err(DecodeError::ExtendedId(0x180))));
}

fn any_message() -> impl Strategy<Value = Message> {
    let finger = (0u8..4).prop_map(Finger);
    let four = any::<[i16; 4]>();
    prop_oneof![
        Just(Message::SystemOn),
        Just(Message::SystemOff),
        (finger.clone(), four).prop_map(|(finger, pwm)| Message::SetTorque { finger, pwm }),
        (finger.clone(), four).prop_map(|(finger, counts)| Message::SetPose { finger, counts }),
        any::<[u16; 3]>().prop_map(|p| Message::SetPeriod {
            position_ms: p[0],
            imu_ms: p[1],
            temperature_ms: p[2]
        }),
        finger.clone().prop_map(Message::RequestFingerPose),
        (finger.clone(), four).prop_map(|(finger, counts)| Message::FingerPose { finger, counts }),
        Just(Message::RequestImu),
        any::<[u16; 3]>().prop_map(|raw| Message::Imu { raw }),
        finger.clone().prop_map(Message::RequestTemperature),
        (finger, any::<[u8; 4]>())
            .prop_map(|(finger, celsius)| Message::Temperature { finger, celsius }),
        Just(Message::RequestHandInfo),
        (
            any::<u16>(),
            any::<u16>(),
            any::<bool>(),
            any::<u8>(),
            any::<u8>()
        )
            .prop_map(|(h, f, left, t, s)| {
                Message::HandInfo(HandInfo {
                    hardware_version: h,
                    firmware_version: f,
                    hand_type: if left {
                        HandType::Left
                    } else {
                        HandType::Right
                    },
                    temperature_c: t,
                    status: HandStatus(s),
                })
            }),
        Just(Message::RequestSerial),
        any::<[u8; 8]>().prop_map(Message::Serial),
    ]
}

proptest! {
    #[test]
    fn round_trip(m in any_message(), device in 0u8..4) {
        let f: CanFrame = m.encode(device).unwrap();
        prop_assert_eq!(decode(&f).unwrap(), (m, device));
    }

    #[test]
    fn decode_never_panics(id in 0u16..0x800, remote in any::<bool>(), data in prop::collection::vec(any::<u8>(), 0..=8)) {
        let frame = if remote { CanFrame::remote_standard(id, data.len()) } else { CanFrame::standard(id, &data) };
        let _ = decode(&frame.unwrap());
    }
}
