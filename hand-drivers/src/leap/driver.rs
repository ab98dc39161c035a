//! The LEAP driver: bring-up, the control cycle, fault reporting and recovery.
//!
//! # Bring-up ([`LeapDriver::bring_up`])
//! 1. Ping motors 0-15; every ID that does not answer is named in one error.
//! 2. Read Hardware Error Status; latched faults are reported per motor (reboot first).
//! 3. Torque off, operating mode (EEPROM, so torque must be off), P/I/D gains (side
//!    joints scaled), Goal Current.
//! 4. Goal position := present position, so enabling torque does not make the hand jump.
//! 5. Torque on, then read Torque Enable back to check every motor took it.
//!
//! Gains are written after the operating mode because a mode change resets them.
//!
//! # Cycle ([`LeapDriver::cycle`])
//! One Sync Write of 16 goal positions (address 116, 4 bytes each) and one Fast Sync Read
//! of current + velocity + position (address 126, 10 bytes each: current i16 at +0,
//! velocity i32 at +2, position i32 at +6). Targets are URDF radians, checked finite and
//! clamped to the URDF limits before conversion. Nothing is allocated.
//!
//! # Faults
//! Every failure is a typed [`LeapError`] and is counted per motor ([`MotorCounters`]).
//! A status byte with the alert bit makes the cycle read Hardware Error Status and fail
//! with the decoded bits of every affected motor; [`LeapDriver::recover`] reboots a motor
//! and configures it again. Recovery's transactions are idempotent (writes of fixed
//! values, reads), so a lost or damaged reply there is retried up to
//! [`RECOVERY_RETRIES`] times before it fails the recovery.

use core::time::Duration;

use super::config::LeapConfig;
use super::error::LeapError;
use super::joints::{JOINT_COUNT, MotorSet};
use super::report::{BringUpReport, HardwareFaults, LeapState, MotorCounters};
use super::units;
use crate::dynamixel::client::{Client, ClientStats, ClientTiming};
use crate::dynamixel::control_table::address;
use crate::dynamixel::instructions::ping::PingReply;
use crate::dynamixel::{DecodeError, HardwareErrorStatus, ReplyError, TransferError};
use crate::transport::SerialPort;

/// Motor IDs in joint order.
pub const MOTOR_IDS: [u8; JOINT_COUNT] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15];
/// Bytes per motor in the cycle's combined read (current 2, velocity 4, position 4).
const STATE_BLOCK_LEN: u16 = 10;

/// How often [`LeapDriver::recover`] retries one of its transactions after a lost or
/// damaged reply.
pub const RECOVERY_RETRIES: u32 = 2;

/// A LEAP hand on a Dynamixel bus.
#[derive(Debug)]
pub struct LeapDriver<P: SerialPort> {
    client: Client<P>,
    config: LeapConfig,
    counters: [MotorCounters; JOINT_COUNT],
    cycles: u64,
    failed_cycles: u64,
    last_state: LeapState,
}

type Result<T, P> = core::result::Result<T, LeapError<<P as SerialPort>::Error>>;

fn joint_of(id: u8) -> Option<usize> {
    MOTOR_IDS.iter().position(|&m| m == id)
}

impl<P: SerialPort> LeapDriver<P> {
    /// A driver on `port` (opened at `config.baud_rate`). Checks the configuration.
    pub fn new(port: P, config: LeapConfig) -> Result<Self, P> {
        config.validate()?;
        let timing = ClientTiming {
            baud_rate: config.baud_rate,
            reply_timeout: Duration::from_micros(
                units::round_to_i32(config.reply_timeout_s * 1e6).max(1) as u64,
            ),
        };
        Ok(Self {
            client: Client::new(port, timing),
            config,
            counters: [MotorCounters::default(); JOINT_COUNT],
            cycles: 0,
            failed_cycles: 0,
            last_state: LeapState::default(),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &LeapConfig {
        &self.config
    }
    /// Per-motor error counters, joint order.
    pub fn counters(&self) -> &[MotorCounters; JOINT_COUNT] {
        &self.counters
    }
    /// Protocol-level counters of the bus.
    pub fn bus_stats(&self) -> ClientStats {
        self.client.stats()
    }
    /// Completed and failed cycles.
    pub fn cycle_counts(&self) -> (u64, u64) {
        (self.cycles, self.failed_cycles)
    }
    /// The last state read successfully.
    pub fn last_state(&self) -> &LeapState {
        &self.last_state
    }
    /// The bus client, for instructions the driver does not wrap.
    pub fn client_mut(&mut self) -> &mut Client<P> {
        &mut self.client
    }
    /// Give the transport back.
    pub fn into_port(self) -> P {
        self.client.into_port()
    }

    /// Count a transaction error against the motor it names.
    fn count(&mut self, error: &TransferError<P::Error>) {
        let Some(joint) = error.motor_id().and_then(joint_of) else {
            return;
        };
        let Some(c) = self.counters.get_mut(joint) else {
            return;
        };
        match error {
            TransferError::Timeout { .. } => c.timeouts += 1,
            TransferError::Decode(DecodeError::Crc { .. }) => c.crc_errors += 1,
            TransferError::Reply(ReplyError::Motor { error, .. }) => {
                if error.kind().is_some() {
                    c.status_errors += 1;
                }
                if error.alert() {
                    c.alerts += 1;
                }
            }
            _ => {}
        }
    }

    /// Run an idempotent transaction, retrying lost or damaged replies.
    fn transfer_retrying<T>(
        &mut self,
        step: &'static str,
        mut attempt: impl FnMut(&mut Client<P>) -> core::result::Result<T, TransferError<P::Error>>,
    ) -> Result<T, P> {
        let mut retries = 0;
        loop {
            match attempt(&mut self.client) {
                Ok(value) => return Ok(value),
                Err(error) if error.is_transient() && retries < RECOVERY_RETRIES => {
                    self.count(&error);
                    retries += 1;
                }
                Err(error) => return self.transfer(step, Err(error)),
            }
        }
    }

    fn transfer<T>(
        &mut self,
        step: &'static str,
        result: core::result::Result<T, TransferError<P::Error>>,
    ) -> Result<T, P> {
        result.map_err(|error| {
            self.count(&error);
            LeapError::Transfer { step, error }
        })
    }

    /// Ping every motor; all that fail are named in one error.
    pub fn ping_all(&mut self) -> Result<[PingReply; JOINT_COUNT], P> {
        let mut replies = [PingReply {
            id: 0,
            model_number: 0,
            firmware_version: 0,
        }; JOINT_COUNT];
        let mut missing = MotorSet::new();
        for (slot, &id) in replies.iter_mut().zip(&MOTOR_IDS) {
            // One retry: a single corrupted reply should not fail a bring-up.
            let mut result = self.client.ping(id);
            if let Err(error) = &result {
                self.count(error);
                result = self.client.ping(id);
            }
            match result {
                Ok(reply) => *slot = reply,
                Err(error) => {
                    self.count(&error);
                    missing.insert(id);
                }
            }
        }
        if missing.is_empty() {
            Ok(replies)
        } else {
            Err(LeapError::MissingMotors { missing })
        }
    }

    /// Read one byte from every motor with a fast sync read.
    fn read_byte_all(&mut self, step: &'static str, address: u16) -> Result<[u8; JOINT_COUNT], P> {
        let mut values = [0u8; JOINT_COUNT];
        let result = self.client.fast_sync_read(address, 1, &MOTOR_IDS, |block| {
            if let Some(slot) = joint_of(block.id).and_then(|j| values.get_mut(j))
                && let Some(&v) = block.data.first()
            {
                *slot = v;
            }
        });
        self.transfer(step, result)?;
        Ok(values)
    }

    /// Read Hardware Error Status of every motor (and remember it in the counters).
    pub fn read_hardware_errors(&mut self) -> Result<HardwareFaults, P> {
        let raw =
            self.read_byte_all("read hardware error status", address::HARDWARE_ERROR_STATUS)?;
        let mut faults = HardwareFaults::default();
        for ((f, c), r) in faults.0.iter_mut().zip(self.counters.iter_mut()).zip(raw) {
            *f = HardwareErrorStatus(r);
            c.hardware_error = *f;
        }
        Ok(faults)
    }

    fn sync_write_u8(&mut self, step: &'static str, address: u16, value: u8) -> Result<(), P> {
        let data = [[value]; JOINT_COUNT];
        let entries = MOTOR_IDS.iter().zip(&data).map(|(&id, d)| (id, &d[..]));
        let result = self.client.sync_write(address, 1, entries);
        self.transfer(step, result)
    }

    fn sync_write_gain(&mut self, step: &'static str, address: u16, gain: u16) -> Result<(), P> {
        let data: [[u8; 2]; JOINT_COUNT] =
            core::array::from_fn(|j| self.config.gain_for(MOTOR_IDS[j], gain).to_le_bytes());
        let entries = MOTOR_IDS.iter().zip(&data).map(|(&id, d)| (id, &d[..]));
        let result = self.client.sync_write(address, 2, entries);
        self.transfer(step, result)
    }

    fn write_goal_ticks(
        &mut self,
        step: &'static str,
        ticks: &[i32; JOINT_COUNT],
    ) -> Result<(), P> {
        let data: [[u8; 4]; JOINT_COUNT] = core::array::from_fn(|j| ticks[j].to_le_bytes());
        let entries = MOTOR_IDS.iter().zip(&data).map(|(&id, d)| (id, &d[..]));
        let result = self.client.sync_write(address::GOAL_POSITION, 4, entries);
        self.transfer(step, result)
    }

    /// Bring the hand up (see the module docs).
    pub fn bring_up(&mut self) -> Result<BringUpReport, P> {
        let motors = self.ping_all()?;
        let faults = self.read_hardware_errors()?;
        if !faults.motors().is_empty() {
            return Err(LeapError::HardwareFault(faults));
        }
        self.sync_write_u8("bring-up: torque off", address::TORQUE_ENABLE, 0)?;
        let mode = self.config.operating_mode;
        self.sync_write_u8("bring-up: operating mode", address::OPERATING_MODE, mode)?;
        let (p, i, d) = (
            self.config.position_p_gain,
            self.config.position_i_gain,
            self.config.position_d_gain,
        );
        self.sync_write_gain("bring-up: P gain", address::POSITION_P_GAIN, p)?;
        self.sync_write_gain("bring-up: I gain", address::POSITION_I_GAIN, i)?;
        self.sync_write_gain("bring-up: D gain", address::POSITION_D_GAIN, d)?;
        let current = units::ma_to_current_units(self.config.goal_current_ma).to_le_bytes();
        let data = [current; JOINT_COUNT];
        let entries = MOTOR_IDS.iter().zip(&data).map(|(&id, d)| (id, &d[..]));
        let result = self.client.sync_write(address::GOAL_CURRENT, 2, entries);
        self.transfer("bring-up: goal current", result)?;
        let present = self.read_present_ticks("bring-up: read present position")?;
        self.write_goal_ticks("bring-up: hold present position", &present)?;
        self.sync_write_u8("bring-up: torque on", address::TORQUE_ENABLE, 1)?;
        let torque = self.read_byte_all("bring-up: check torque", address::TORQUE_ENABLE)?;
        let off: MotorSet = MOTOR_IDS
            .iter()
            .zip(torque)
            .filter(|(_, t)| *t != 1)
            .map(|(&id, _)| id)
            .collect();
        if !off.is_empty() {
            return Err(LeapError::TorqueNotEnabled { motors: off });
        }
        let state = self.read_state()?;
        Ok(BringUpReport { motors, state })
    }

    fn read_present_ticks(&mut self, step: &'static str) -> Result<[i32; JOINT_COUNT], P> {
        let mut ticks = [0i32; JOINT_COUNT];
        let result =
            self.client
                .fast_sync_read(address::PRESENT_POSITION, 4, &MOTOR_IDS, |block| {
                    if let Some(slot) = joint_of(block.id).and_then(|j| ticks.get_mut(j))
                        && let Some(b) = block.data.get(..4)
                    {
                        *slot = i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                    }
                });
        self.transfer(step, result)?;
        Ok(ticks)
    }

    /// Read current, velocity and position of every motor.
    pub fn read_state(&mut self) -> Result<LeapState, P> {
        let mut state = LeapState::default();
        let mut alerts = MotorSet::new();
        let result = self.client.fast_sync_read(
            address::PRESENT_CURRENT,
            STATE_BLOCK_LEN,
            &MOTOR_IDS,
            |block| {
                let (Some(j), Some(b)) = (joint_of(block.id), block.data.get(..10)) else {
                    return;
                };
                if block.error.alert() {
                    alerts.insert(block.id);
                }
                let current = i16::from_le_bytes([b[0], b[1]]);
                let velocity = i32::from_le_bytes([b[2], b[3], b[4], b[5]]);
                let position = i32::from_le_bytes([b[6], b[7], b[8], b[9]]);
                if let (Some(p), Some(v), Some(c)) = (
                    state.position_rad.get_mut(j),
                    state.velocity_rad_s.get_mut(j),
                    state.current_a.get_mut(j),
                ) {
                    *p = units::ticks_to_urdf_rad(position);
                    *v = units::velocity_units_to_rad_s(velocity);
                    *c = units::current_units_to_a(current);
                }
            },
        );
        self.transfer("read state", result)?;
        self.last_state = state;
        if !alerts.is_empty() {
            for id in alerts.iter() {
                if let Some(c) = joint_of(id).and_then(|j| self.counters.get_mut(j)) {
                    c.alerts += 1;
                }
            }
            let faults = self.read_hardware_errors()?;
            return Err(LeapError::HardwareFault(faults));
        }
        Ok(state)
    }

    /// One control cycle: send `targets` (URDF rad, clamped to the limits) and read the
    /// state back.
    pub fn cycle(&mut self, targets: &[f64; JOINT_COUNT]) -> Result<LeapState, P> {
        let result = self.cycle_inner(targets);
        match result {
            Ok(_) => self.cycles += 1,
            Err(_) => self.failed_cycles += 1,
        }
        result
    }

    fn cycle_inner(&mut self, targets: &[f64; JOINT_COUNT]) -> Result<LeapState, P> {
        if let Some(joint) = targets.iter().position(|t| !t.is_finite()) {
            return Err(LeapError::NonFiniteTarget { joint });
        }
        let mut clamped = *targets;
        self.config.clamp_targets(&mut clamped);
        let ticks: [i32; JOINT_COUNT] =
            core::array::from_fn(|j| units::urdf_rad_to_ticks(clamped[j]));
        self.write_goal_ticks("cycle: write goal positions", &ticks)?;
        self.read_state()
    }

    /// Ping every motor and report the ones that do not answer (after a cycle timeout,
    /// to find out which motor broke the combined reply).
    pub fn diagnose(&mut self) -> Result<(), P> {
        self.ping_all().map(|_| ())
    }

    /// Torque off on every motor (the hand goes limp: only for a deliberate stop).
    pub fn torque_off(&mut self) -> Result<(), P> {
        self.sync_write_u8("torque off", address::TORQUE_ENABLE, 0)
    }

    /// Reboot motor `id` (clears a hardware-error shutdown), wait until it answers again,
    /// then configure it as bring-up does and enable its torque holding its position.
    pub fn recover(&mut self, id: u8) -> Result<(), P> {
        let result = self.client.reboot(id);
        self.transfer("recover: reboot", result)?;
        let deadline = self
            .client
            .port()
            .deadline_after(Duration::from_millis(500));
        loop {
            match self.client.ping(id) {
                Ok(_) => break,
                Err(error) if self.client.port().is_past(&deadline) => {
                    self.count(&error);
                    return Err(LeapError::Transfer {
                        step: "recover: wait for reboot",
                        error,
                    });
                }
                Err(_) => {}
            }
        }
        let mode = self.config.operating_mode;
        let writes: [(&'static str, u16, [u8; 2], usize); 5] = [
            (
                "recover: operating mode",
                address::OPERATING_MODE,
                [mode, 0],
                1,
            ),
            (
                "recover: P gain",
                address::POSITION_P_GAIN,
                self.config
                    .gain_for(id, self.config.position_p_gain)
                    .to_le_bytes(),
                2,
            ),
            (
                "recover: I gain",
                address::POSITION_I_GAIN,
                self.config
                    .gain_for(id, self.config.position_i_gain)
                    .to_le_bytes(),
                2,
            ),
            (
                "recover: D gain",
                address::POSITION_D_GAIN,
                self.config
                    .gain_for(id, self.config.position_d_gain)
                    .to_le_bytes(),
                2,
            ),
            (
                "recover: goal current",
                address::GOAL_CURRENT,
                self.config.goal_current_ma.to_le_bytes(),
                2,
            ),
        ];
        for (step, addr, bytes, len) in writes {
            let data = bytes.get(..len).unwrap_or(&[]);
            self.transfer_retrying(step, |c| c.write(id, addr, data))?;
        }
        let mut position = [0u8; 4];
        self.transfer_retrying("recover: read position", |c| {
            c.read(id, address::PRESENT_POSITION, &mut position)
        })?;
        self.transfer_retrying("recover: hold position", |c| {
            c.write(id, address::GOAL_POSITION, &position)
        })?;
        self.transfer_retrying("recover: torque on", |c| {
            c.write(id, address::TORQUE_ENABLE, &[1])
        })?;
        if let Some(c) = joint_of(id).and_then(|j| self.counters.get_mut(j)) {
            c.hardware_error = HardwareErrorStatus(0);
        }
        Ok(())
    }
}
