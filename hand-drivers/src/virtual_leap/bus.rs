//! The virtual Dynamixel bus: instruction packets in, status packets out, exactly as 16
//! XC330-M288s on one RS-485 line would answer.
//!
//! Rules modelled:
//! * Ping is always answered (any Status Return Level); a broadcast ping is answered by
//!   every motor, in ID order.
//! * Broadcast Read/Write/Reg Write/Action/Reboot/Factory Reset/Clear execute on every
//!   motor without replies; Sync/Bulk Write never get replies.
//! * Status Return Level 0 = ping only, 1 = ping and reads, 2 = everything (default).
//! * Sync/Bulk Read replies come one per motor in request order and stop at the first
//!   motor that is not there (the next one waits for its predecessor). A Fast Sync/Bulk
//!   Read combined reply needs every requested motor; one missing motor breaks it and
//!   nothing arrives.
//! * A motor only hears packets sent at its own baud rate (when the line rate is known).
//! * A damaged packet addressed to a motor is answered with a CRC Error status.
//! * The status error byte carries the alert bit while a hardware error is latched.

mod reads;
mod writes;

use std::prelude::rust_2024::*;

use super::faults::{Faults, ReplyFate};
use super::motor::VirtualMotor;
use crate::dynamixel::control_table::{self, address};
use crate::dynamixel::instructions::{self as inst, RequestError, ping::PingReply};
use crate::dynamixel::{
    BROADCAST_ID, DecodeError, Instruction, InstructionPacket, StatusError, StatusErrorKind,
};

/// How the virtual hand starts.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualLeapConfig {
    /// Number of motors (16 for a LEAP hand).
    pub motor_count: u8,
    /// ID of the first motor (the others follow).
    pub first_id: u8,
    /// The motors' Baud Rate register, as a line rate (bit/s). A LEAP hand set up for the
    /// LEAP API runs at 4,000,000.
    pub baud_rate: u32,
    /// The motors' Return Delay Time in microseconds (the LEAP README sets it to 0).
    pub return_delay_us: u32,
    /// Seed of the fault generator.
    pub seed: u64,
    /// Initial joint positions (motor ticks); 2048 = flat hand.
    pub initial_ticks: i32,
}

impl Default for VirtualLeapConfig {
    fn default() -> Self {
        Self {
            motor_count: 16,
            first_id: 0,
            baud_rate: 4_000_000,
            return_delay_us: 0,
            seed: 0x1EAF,
            initial_ticks: 2048,
        }
    }
}

/// One reply packet and how long the device waits before sending it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// Return delay of the answering device (us).
    pub delay_us: u64,
    /// The packet.
    pub bytes: Vec<u8>,
}

/// Counters of the virtual bus.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Instruction packets received.
    pub instructions: u64,
    /// Status packets sent.
    pub replies: u64,
    /// Replies lost to injected faults.
    pub dropped: u64,
    /// Replies sent with an injected CRC error.
    pub corrupted: u64,
    /// Damaged instruction packets received.
    pub bad_packets: u64,
}

/// 16 virtual XC330-M288 on one bus.
#[derive(Debug, Clone)]
pub struct VirtualLeapBus {
    motors: Vec<VirtualMotor>,
    /// Injected faults.
    pub faults: Faults,
    stats: BusStats,
    line_baud: Option<u32>,
}

fn status_byte(kind: Option<StatusErrorKind>, motor: &VirtualMotor) -> u8 {
    StatusError::new(kind, motor.alert()).0
}

fn request_error_kind(error: RequestError) -> StatusErrorKind {
    match error {
        RequestError::Length => StatusErrorKind::DataLengthError,
        RequestError::Value => StatusErrorKind::DataRangeError,
    }
}

impl VirtualLeapBus {
    /// A bus of motors per `config`.
    pub fn new(config: &VirtualLeapConfig) -> Self {
        let baud_code = control_table::code_from_baud(config.baud_rate).unwrap_or(6);
        let delay = u8::try_from(config.return_delay_us / 2)
            .unwrap_or(254)
            .min(254);
        let motors = (0..config.motor_count)
            .map(|i| {
                let mut m = VirtualMotor::new(config.first_id.saturating_add(i), baud_code, delay);
                m.place(f64::from(config.initial_ticks));
                m
            })
            .collect();
        Self {
            motors,
            faults: Faults::with_seed(config.seed),
            stats: BusStats::default(),
            line_baud: None,
        }
    }

    /// Counters.
    pub fn stats(&self) -> BusStats {
        self.stats
    }

    /// Tell the bus the rate the client set on the line (None = unknown, hear everything).
    pub fn set_line_baud(&mut self, baud: Option<u32>) {
        self.line_baud = baud;
    }

    /// Motor with `id`.
    pub fn motor(&self, id: u8) -> Option<&VirtualMotor> {
        self.motors.iter().find(|m| m.id() == id)
    }

    /// Motor with `id`, mutably.
    pub fn motor_mut(&mut self, id: u8) -> Option<&mut VirtualMotor> {
        self.motors.iter_mut().find(|m| m.id() == id)
    }

    /// All motors.
    pub fn motors(&self) -> &[VirtualMotor] {
        &self.motors
    }

    /// Latch an overload on motor `id`; returns false if there is no such motor.
    pub fn inject_overload(&mut self, id: u8) -> bool {
        self.motor_mut(id)
            .map(VirtualMotor::inject_overload)
            .is_some()
    }

    /// Advance every motor by `dt` seconds.
    pub fn step(&mut self, dt: f64) {
        self.motors.iter_mut().for_each(|m| m.step(dt));
    }

    fn hears(&self, motor: &VirtualMotor) -> bool {
        motor.is_awake()
            && !self.faults.absent.contains(motor.id())
            && self
                .line_baud
                .is_none_or(|baud| control_table::baud_from_code(motor.baud_code()) == Some(baud))
    }

    fn listening_index(&self, id: u8) -> Option<usize> {
        self.motors
            .iter()
            .position(|m| m.id() == id && self.hears(m))
    }

    fn push_reply(&mut self, out: &mut Vec<Reply>, id: u8, delay_us: u64, mut bytes: Vec<u8>) {
        if self.faults.muted.contains(id) {
            self.stats.dropped += 1;
            return;
        }
        match self.faults.fate() {
            ReplyFate::Drop => {
                self.stats.dropped += 1;
                return;
            }
            ReplyFate::Corrupt => {
                if let Some(last) = bytes.last_mut() {
                    *last ^= 0x5A;
                }
                self.stats.corrupted += 1;
            }
            ReplyFate::Deliver => {}
        }
        self.stats.replies += 1;
        out.push(Reply { delay_us, bytes });
    }

    fn status(
        &mut self,
        out: &mut Vec<Reply>,
        index: usize,
        kind: Option<StatusErrorKind>,
        params: &[u8],
    ) {
        let Some(motor) = self.motors.get(index) else {
            return;
        };
        let (id, delay, error) = (
            motor.id(),
            motor.return_delay_us(),
            status_byte(kind, motor),
        );
        let mut buf = vec![0u8; 16 + params.len() * 2];
        if let Ok(n) = inst::encode_status(&mut buf, id, error, params) {
            buf.truncate(n);
            self.push_reply(out, id, delay, buf);
        }
    }

    /// Answer a damaged packet: the motor it names replies with a CRC error.
    pub fn handle_decode_error(&mut self, error: &DecodeError, out: &mut Vec<Reply>) {
        self.stats.bad_packets += 1;
        if let DecodeError::Crc { id, .. } = *error
            && id != BROADCAST_ID
            && let Some(i) = self.listening_index(id)
            && self
                .motors
                .get(i)
                .is_some_and(|m| m.status_return_level() >= 2)
        {
            self.status(out, i, Some(StatusErrorKind::CrcError), &[]);
        }
    }

    /// Execute one instruction packet and append the replies the bus would carry.
    pub fn handle(&mut self, packet: &InstructionPacket<'_>, out: &mut Vec<Reply>) {
        self.stats.instructions += 1;
        let Some(instruction) = Instruction::from_code(packet.instruction) else {
            self.unicast_error(packet.id, StatusErrorKind::InstructionError, out);
            return;
        };
        match instruction {
            Instruction::Ping => self.ping(packet.id, out),
            Instruction::Read => self.read(packet, out),
            Instruction::Write | Instruction::RegWrite => self.write(packet, instruction, out),
            Instruction::Action => self.for_each_target(packet.id, out, |m| m.action()),
            Instruction::Reboot => self.reboot(packet.id, out),
            Instruction::FactoryReset => match inst::factory_reset::parse_request(packet.params) {
                // Firmware 42+ ignores "reset everything" sent to the broadcast ID.
                Ok(inst::factory_reset::FactoryResetMode::All) if packet.id == BROADCAST_ID => {}
                Ok(mode) => self.for_each_target(packet.id, out, |m| {
                    m.factory_reset(mode);
                    Ok(())
                }),
                Err(e) => self.unicast_error(packet.id, request_error_kind(e), out),
            },
            Instruction::Clear => match inst::clear::parse_request(packet.params) {
                Ok(()) => self.for_each_target(packet.id, out, VirtualMotor::clear_multi_turn),
                Err(e) => self.unicast_error(packet.id, request_error_kind(e), out),
            },
            Instruction::SyncWrite => self.sync_write(packet),
            Instruction::BulkWrite => self.bulk_write(packet),
            Instruction::SyncRead | Instruction::FastSyncRead => {
                self.sync_read(packet, instruction, out)
            }
            Instruction::BulkRead | Instruction::FastBulkRead => {
                self.bulk_read(packet, instruction, out)
            }
            Instruction::Status => {}
        }
    }

    fn unicast_error(&mut self, id: u8, kind: StatusErrorKind, out: &mut Vec<Reply>) {
        if id == BROADCAST_ID {
            return;
        }
        if let Some(i) = self.listening_index(id)
            && self
                .motors
                .get(i)
                .is_some_and(|m| m.status_return_level() >= 2)
        {
            self.status(out, i, Some(kind), &[]);
        }
    }

    fn ping(&mut self, id: u8, out: &mut Vec<Reply>) {
        let targets: Vec<usize> = if id == BROADCAST_ID {
            let mut ids: Vec<(u8, usize)> = (0..self.motors.len())
                .filter(|&i| self.motors.get(i).is_some_and(|m| self.hears(m)))
                .filter_map(|i| self.motors.get(i).map(|m| (m.id(), i)))
                .collect();
            ids.sort_unstable();
            ids.into_iter().map(|(_, i)| i).collect()
        } else {
            self.listening_index(id).into_iter().collect()
        };
        for i in targets {
            let Some(m) = self.motors.get(i) else {
                continue;
            };
            let reply = PingReply {
                id: m.id(),
                model_number: control_table::XC330_M288_MODEL_NUMBER,
                firmware_version: m.get(address::FIRMWARE_VERSION) as u8,
            };
            let (error, delay) = (status_byte(None, m), m.return_delay_us());
            let mut buf = vec![0u8; 32];
            if let Ok(n) = inst::ping::encode_reply(&mut buf, error, &reply) {
                buf.truncate(n);
                self.push_reply(out, reply.id, delay, buf);
            }
        }
    }
}

#[cfg(test)]
#[path = "bus_tests.rs"]
mod tests;
