//! Allegro Hand v4 CAN messages: identifiers, payloads, encode and decode.
//!
//! ```text
//! wire ID (11 bits) = message_id << 2 | device_id        device_id: 2 bits, 0 by default
//!
//! msg   wire(dev 0)  dir        DLC  payload
//! 0x40  0x100        PC->hand   0    SYSTEM_ON (servo on)
//! 0x41  0x104        PC->hand   0    SYSTEM_OFF (servo off)
//! 0x60+f 0x180+4f    PC->hand   8    SET_TORQUE finger f: 4 x i16 LE PWM duty, joints 0..3
//! 0xE0+f 0x380+4f    PC->hand   8    SET_POSE finger f: 4 x i16 LE counts (declared; unused on v4)
//! 0x81  0x204        PC->hand   6    SET_PERIOD: 3 x u16 LE ms [position, IMU, temperature]; 0 stops
//! 0x68  0x1A0        PC->hand   6    CONFIG (layout disputed between drivers: decoded raw only)
//! 0x20+f 0x080+4f    hand->PC   8    FINGER_POSE finger f: 4 x i16 LE counts (RTR = request)
//! 0x30  0x0C0        hand->PC   6    IMU: 3 x u16 raw (byte order unverified: raw only)
//! 0x38+f 0x0E0+4f    hand->PC   >=4  TEMPERATURE finger f: 4 x u8 deg C, one per joint
//! 0x80  0x200        RTR/reply  0/7  HAND_INFO: hw ver (u16 LE), fw ver (u16 LE), hand type, temp, status
//! 0x88  0x220        RTR/reply  0/8  SERIAL: 8 ASCII characters ("SAH040" + these)
//! ```
//! Fingers on CAN: 0 index, 1 middle, 2 ring, 3 thumb. Requests are remote frames (RTR,
//! DLC 0); replies are data frames with the same message ID. The receiver ignores the
//! two device bits, as the official drivers do, but reports them.
//!
//! Source: hardware-protocols.md §1 (SimLab ROS1 driver, Wonik ROS2 SDK, SocketCAN demo).

use embedded_can::{Frame, Id, StandardId};

/// A finger on the CAN bus (0 index, 1 middle, 2 ring, 3 thumb).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Finger(u8);

impl Finger {
    /// All four, in CAN order.
    pub const ALL: [Finger; 4] = [Finger(0), Finger(1), Finger(2), Finger(3)];

    /// Finger `index` (0..=3).
    pub fn new(index: u8) -> Option<Self> {
        (index < 4).then_some(Self(index))
    }
    /// Its index (0..=3).
    pub fn index(self) -> u8 {
        self.0
    }
    /// Name.
    pub fn name(self) -> &'static str {
        match self.0 {
            0 => "index",
            1 => "middle",
            2 => "ring",
            _ => "thumb",
        }
    }
}

/// Message IDs (before the `<< 2 | device` wire rule).
#[allow(missing_docs)]
pub mod message_id {
    pub const SYSTEM_ON: u16 = 0x40;
    pub const SYSTEM_OFF: u16 = 0x41;
    pub const SET_TORQUE: u16 = 0x60;
    pub const CONFIG: u16 = 0x68;
    pub const SET_PERIOD: u16 = 0x81;
    pub const SET_POSE: u16 = 0xE0;
    pub const FINGER_POSE: u16 = 0x20;
    pub const IMU: u16 = 0x30;
    pub const TEMPERATURE: u16 = 0x38;
    pub const HAND_INFO: u16 = 0x80;
    pub const SERIAL: u16 = 0x88;
}

/// Wire ID of `message` for `device` (0..=3).
pub fn wire_id(message: u16, device: u8) -> u16 {
    (message << 2) | u16::from(device & 0x03)
}

/// Which hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandType {
    /// Right hand (byte value 0).
    Right,
    /// Left hand (any other value).
    Left,
}

/// Status bits of the hand-info reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HandStatus(pub u8);

impl HandStatus {
    /// Bit 0: servo on.
    pub fn servo_on(self) -> bool {
        self.0 & 0x01 != 0
    }
    /// Bit 1: high-temperature fault.
    pub fn high_temperature(self) -> bool {
        self.0 & 0x02 != 0
    }
    /// Bit 2: internal communication fault.
    pub fn internal_communication_fault(self) -> bool {
        self.0 & 0x04 != 0
    }
}

/// The hand-info reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HandInfo {
    /// Hardware version.
    pub hardware_version: u16,
    /// Firmware version.
    pub firmware_version: u16,
    /// Right or left.
    pub hand_type: HandType,
    /// Board temperature (deg C).
    pub temperature_c: u8,
    /// Status bits.
    pub status: HandStatus,
}

/// Every Allegro v4 message, both directions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// Servo on.
    SystemOn,
    /// Servo off.
    SystemOff,
    /// PWM duty for one finger's four joints.
    SetTorque {
        /// Finger.
        finger: Finger,
        /// PWM duty per joint (±1200 full scale).
        pwm: [i16; 4],
    },
    /// Position command for one finger (declared by the protocol, unused by v4 drivers).
    SetPose {
        /// Finger.
        finger: Finger,
        /// Encoder counts per joint.
        counts: [i16; 4],
    },
    /// Stream periods (ms); 0 stops a stream.
    SetPeriod {
        /// Position stream period (ms).
        position_ms: u16,
        /// IMU stream period (ms).
        imu_ms: u16,
        /// Temperature stream period (ms).
        temperature_ms: u16,
    },
    /// Configuration frame (raw payload: its layout is disputed, dexmulti never sends it).
    Config {
        /// Payload bytes.
        raw: [u8; 6],
        /// Payload length.
        len: u8,
    },
    /// Request one finger's positions (remote frame).
    RequestFingerPose(Finger),
    /// One finger's positions.
    FingerPose {
        /// Finger.
        finger: Finger,
        /// Encoder counts per joint.
        counts: [i16; 4],
    },
    /// Request the IMU reading (remote frame).
    RequestImu,
    /// IMU raw values (roll, pitch, yaw), little-endian u16 as read by the ROS2 SDK.
    Imu {
        /// Raw values.
        raw: [u16; 3],
    },
    /// Request one finger's temperatures (remote frame).
    RequestTemperature(Finger),
    /// One finger's joint temperatures (deg C).
    Temperature {
        /// Finger.
        finger: Finger,
        /// Per joint.
        celsius: [u8; 4],
    },
    /// Request hand information (remote frame).
    RequestHandInfo,
    /// Hand information.
    HandInfo(HandInfo),
    /// Request the serial number (remote frame).
    RequestSerial,
    /// Serial number characters (the full serial is "SAH040" followed by these).
    Serial([u8; 8]),
}

/// A frame that is not a valid Allegro v4 message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// 29-bit identifiers are never used by the hand.
    #[error("extended CAN identifier {0:#010x} is not an Allegro message")]
    ExtendedId(u32),
    /// No such message.
    #[error("unknown Allegro message id {message:#04x} (wire id {wire:#05x})")]
    Unknown {
        /// Message ID.
        message: u16,
        /// Wire ID.
        wire: u16,
    },
    /// The payload length does not match the message.
    #[error("Allegro message {message:#04x}: {len} data bytes, expected {expected}")]
    Length {
        /// Message ID.
        message: u16,
        /// Received length.
        len: usize,
        /// Expected length.
        expected: &'static str,
    },
}

fn i16x4(data: &[u8]) -> Option<[i16; 4]> {
    let d = data.get(..8)?;
    Some(core::array::from_fn(|j| {
        i16::from_le_bytes([d[2 * j], d[2 * j + 1]])
    }))
}

fn finger_of(message: u16) -> Finger {
    Finger((message & 0x03) as u8)
}

/// Decode a frame; returns the message and the device ID it carried.
pub fn decode<F: Frame>(frame: &F) -> Result<(Message, u8), DecodeError> {
    let wire = match frame.id() {
        Id::Standard(id) => id.as_raw(),
        Id::Extended(id) => return Err(DecodeError::ExtendedId(id.as_raw())),
    };
    let message = wire >> 2;
    let device = (wire & 0x03) as u8;
    let data = frame.data();
    let remote = frame.is_remote_frame();
    let len_error = |expected| DecodeError::Length {
        message,
        len: data.len(),
        expected,
    };
    let decoded = match message {
        message_id::SYSTEM_ON => Message::SystemOn,
        message_id::SYSTEM_OFF => Message::SystemOff,
        0x60..=0x63 => Message::SetTorque {
            finger: finger_of(message),
            pwm: i16x4(data).ok_or(len_error("8"))?,
        },
        0xE0..=0xE3 => Message::SetPose {
            finger: finger_of(message),
            counts: i16x4(data).ok_or(len_error("8"))?,
        },
        message_id::SET_PERIOD => {
            let d = data.get(..6).ok_or(len_error("6"))?;
            Message::SetPeriod {
                position_ms: u16::from_le_bytes([d[0], d[1]]),
                imu_ms: u16::from_le_bytes([d[2], d[3]]),
                temperature_ms: u16::from_le_bytes([d[4], d[5]]),
            }
        }
        message_id::CONFIG => {
            let mut raw = [0u8; 6];
            let n = data.len().min(6);
            raw.get_mut(..n)
                .ok_or(len_error("<= 6"))?
                .copy_from_slice(data.get(..n).unwrap_or(&[]));
            Message::Config { raw, len: n as u8 }
        }
        0x20..=0x23 if remote => Message::RequestFingerPose(finger_of(message)),
        0x20..=0x23 => Message::FingerPose {
            finger: finger_of(message),
            counts: i16x4(data).ok_or(len_error("8"))?,
        },
        message_id::IMU if remote => Message::RequestImu,
        message_id::IMU => {
            let d = data.get(..6).ok_or(len_error("6"))?;
            Message::Imu {
                raw: core::array::from_fn(|i| u16::from_le_bytes([d[2 * i], d[2 * i + 1]])),
            }
        }
        0x38..=0x3B if remote => Message::RequestTemperature(finger_of(message)),
        0x38..=0x3B => {
            let d = data.get(..4).ok_or(len_error(">= 4"))?;
            Message::Temperature {
                finger: finger_of(message),
                celsius: [d[0], d[1], d[2], d[3]],
            }
        }
        message_id::HAND_INFO if remote => Message::RequestHandInfo,
        message_id::HAND_INFO => {
            let d = data.get(..7).ok_or(len_error("7"))?;
            Message::HandInfo(HandInfo {
                hardware_version: u16::from_le_bytes([d[0], d[1]]),
                firmware_version: u16::from_le_bytes([d[2], d[3]]),
                hand_type: if d[4] == 0 {
                    HandType::Right
                } else {
                    HandType::Left
                },
                temperature_c: d[5],
                status: HandStatus(d[6]),
            })
        }
        message_id::SERIAL if remote => Message::RequestSerial,
        message_id::SERIAL => {
            let d = data.get(..8).ok_or(len_error("8"))?;
            Message::Serial([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]])
        }
        _ => return Err(DecodeError::Unknown { message, wire }),
    };
    Ok((decoded, device))
}

fn le_i16x4(values: &[i16; 4]) -> [u8; 8] {
    let mut out = [0u8; 8];
    for (chunk, v) in out.chunks_exact_mut(2).zip(values) {
        chunk.copy_from_slice(&v.to_le_bytes());
    }
    out
}

impl Message {
    /// Encode for `device` (0..=3) into any `embedded-can` frame type.
    pub fn encode<F: Frame>(&self, device: u8) -> Option<F> {
        let (message, remote, data, len): (u16, bool, [u8; 8], usize) = match *self {
            Message::SystemOn => (message_id::SYSTEM_ON, false, [0; 8], 0),
            Message::SystemOff => (message_id::SYSTEM_OFF, false, [0; 8], 0),
            Message::SetTorque { finger, pwm } => (
                message_id::SET_TORQUE + u16::from(finger.0),
                false,
                le_i16x4(&pwm),
                8,
            ),
            Message::SetPose { finger, counts } => (
                message_id::SET_POSE + u16::from(finger.0),
                false,
                le_i16x4(&counts),
                8,
            ),
            Message::SetPeriod {
                position_ms,
                imu_ms,
                temperature_ms,
            } => {
                let mut d = [0u8; 8];
                d[..2].copy_from_slice(&position_ms.to_le_bytes());
                d[2..4].copy_from_slice(&imu_ms.to_le_bytes());
                d[4..6].copy_from_slice(&temperature_ms.to_le_bytes());
                (message_id::SET_PERIOD, false, d, 6)
            }
            Message::Config { raw, len } => {
                let mut d = [0u8; 8];
                d[..6].copy_from_slice(&raw);
                (message_id::CONFIG, false, d, usize::from(len.min(6)))
            }
            Message::RequestFingerPose(finger) => (
                message_id::FINGER_POSE + u16::from(finger.0),
                true,
                [0; 8],
                0,
            ),
            Message::FingerPose { finger, counts } => (
                message_id::FINGER_POSE + u16::from(finger.0),
                false,
                le_i16x4(&counts),
                8,
            ),
            Message::RequestImu => (message_id::IMU, true, [0; 8], 0),
            Message::Imu { raw } => {
                let mut d = [0u8; 8];
                for (chunk, v) in d.chunks_exact_mut(2).zip(&raw) {
                    chunk.copy_from_slice(&v.to_le_bytes());
                }
                (message_id::IMU, false, d, 6)
            }
            Message::RequestTemperature(finger) => (
                message_id::TEMPERATURE + u16::from(finger.0),
                true,
                [0; 8],
                0,
            ),
            Message::Temperature { finger, celsius } => {
                let mut d = [0u8; 8];
                d[..4].copy_from_slice(&celsius);
                (message_id::TEMPERATURE + u16::from(finger.0), false, d, 4)
            }
            Message::RequestHandInfo => (message_id::HAND_INFO, true, [0; 8], 0),
            Message::HandInfo(info) => {
                let mut d = [0u8; 8];
                d[..2].copy_from_slice(&info.hardware_version.to_le_bytes());
                d[2..4].copy_from_slice(&info.firmware_version.to_le_bytes());
                d[4] = match info.hand_type {
                    HandType::Right => 0,
                    HandType::Left => 1,
                };
                d[5] = info.temperature_c;
                d[6] = info.status.0;
                (message_id::HAND_INFO, false, d, 7)
            }
            Message::RequestSerial => (message_id::SERIAL, true, [0; 8], 0),
            Message::Serial(chars) => (message_id::SERIAL, false, chars, 8),
        };
        let id = StandardId::new(wire_id(message, device))?;
        if remote {
            F::new_remote(id, 0)
        } else {
            F::new(id, data.get(..len)?)
        }
    }
}

#[cfg(test)]
#[path = "protocol_tests.rs"]
mod tests;
