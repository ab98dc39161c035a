//! The Allegro v4 driver: session start/stop, the 333 Hz PD loop, watchdog and safe action.
//!
//! # Session ([`AllegroDriver::start`], [`AllegroDriver::stop`])
//! Start, as the official drivers do: drain pending frames (up to 100), SYSTEM_OFF,
//! request hand info and serial (remote frames), SET_PERIOD {period, 0, 0}, SYSTEM_ON;
//! then wait for the first complete position set and make it the target, so enabling
//! the servos does not move the hand. Stop: SET_PERIOD {0, 0, 0}, SYSTEM_OFF.
//!
//! # Control ([`AllegroDriver::poll`])
//! Event-driven like SimLab's driver: whenever the fourth FINGER_POSE frame of a cycle
//! arrives, the PD law ([`super::pd`]) runs once and four SET_TORQUE frames go out.
//! `poll` never blocks and allocates nothing: it drains at most [`MAX_FRAMES_PER_POLL`]
//! frames with `embedded_can::nb::Can::receive`, so it can run inside a real-time tick.
//! The sample interval fed to the velocity estimate is the stream period times the
//! number of periods since the last complete set (the hand samples on its own clock;
//! the host's poll timing would only add jitter).
//!
//! # Watchdog and safe action
//! No complete set for `watchdog_periods` periods trips the watchdog: `poll` returns
//! [`AllegroError::Watchdog`] once, the fault latches ([`AllegroDriver::fault`]) and
//! from then on the driver only applies the configured [`SafeAction`] every period
//! (default: keep sending the last torques, so a held object stays held) until
//! [`AllegroDriver::clear_fault`].

use core::time::Duration;

use embedded_can::Frame;

use super::assembler::PositionAssembler;
use super::config::{AllegroConfig, SafeAction};
use super::error::AllegroError;
use super::joints::JOINT_COUNT;
use super::pd::PdController;
use super::protocol::{Finger, Message, decode};
use super::report::{AllegroCounters, AllegroFault, AllegroState, HandQuery, SessionInfo};
use crate::can::CanInterface;
use crate::transport::Clock;

/// Frames handled per [`AllegroDriver::poll`] at most (bounds the tick's work).
pub const MAX_FRAMES_PER_POLL: usize = 64;

/// An Allegro Hand v4 on a CAN bus.
#[derive(Debug)]
pub struct AllegroDriver<B: CanInterface> {
    bus: B,
    config: AllegroConfig,
    pd: PdController,
    assembler: PositionAssembler,
    target: [f64; JOINT_COUNT],
    state: AllegroState,
    last_set_ns: Option<u64>,
    last_torque: [i16; JOINT_COUNT],
    fault: Option<AllegroFault>,
    last_safe_action_ns: u64,
    counters: AllegroCounters,
}

type Result<T, B> = core::result::Result<T, AllegroError<<B as embedded_can::nb::Can>::Error>>;

impl<B: CanInterface> AllegroDriver<B> {
    /// A driver on `bus`; checks the configuration.
    pub fn new(bus: B, config: AllegroConfig) -> Result<Self, B> {
        config.validate().map_err(AllegroError::Config)?;
        Ok(Self {
            bus,
            config,
            pd: PdController::new(),
            assembler: PositionAssembler::new(),
            target: [0.0; JOINT_COUNT],
            state: AllegroState::default(),
            last_set_ns: None,
            last_torque: [0; JOINT_COUNT],
            fault: None,
            last_safe_action_ns: 0,
            counters: AllegroCounters::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &AllegroConfig {
        &self.config
    }
    /// The state at the last complete set.
    pub fn state(&self) -> &AllegroState {
        &self.state
    }
    /// Counters.
    pub fn counters(&self) -> AllegroCounters {
        AllegroCounters {
            repeated_frames: self.assembler.repeated_frames(),
            ..self.counters
        }
    }
    /// The latched fault, if any.
    pub fn fault(&self) -> Option<AllegroFault> {
        self.fault
    }
    /// Current target (rad, clamped).
    pub fn target(&self) -> &[f64; JOINT_COUNT] {
        &self.target
    }
    /// The transport.
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }
    /// Give the transport back.
    pub fn into_bus(self) -> B {
        self.bus
    }

    /// Clear a latched fault: PD control resumes with the next complete set.
    pub fn clear_fault(&mut self) {
        self.fault = None;
        self.pd.reset();
        self.last_set_ns = None;
    }

    /// Set the joint targets (rad); clamped to the joint limits.
    pub fn set_target(&mut self, target: &[f64; JOINT_COUNT]) -> Result<(), B> {
        if let Some(joint) = target.iter().position(|t| !t.is_finite()) {
            return Err(AllegroError::NonFiniteTarget { joint });
        }
        let limits = self
            .config
            .lower_limits_rad
            .iter()
            .zip(&self.config.upper_limits_rad);
        for ((slot, goal), (lo, hi)) in self.target.iter_mut().zip(target).zip(limits) {
            *slot = goal.clamp(*lo, *hi);
        }
        Ok(())
    }

    fn send(&mut self, step: &'static str, message: Message) -> Result<bool, B> {
        let Some(frame) = message.encode::<B::Frame>(self.config.device_id) else {
            return Ok(false);
        };
        match self.bus.transmit(&frame) {
            Ok(_) => Ok(true),
            Err(nb::Error::WouldBlock) => {
                self.counters.transmit_refused += 1;
                Ok(false)
            }
            Err(nb::Error::Other(error)) => Err(AllegroError::Bus { step, error }),
        }
    }

    fn send_torques(&mut self, pwm: &[i16; JOINT_COUNT]) -> Result<(), B> {
        for finger in Finger::ALL {
            let base = usize::from(finger.index()) * 4;
            let values = [pwm[base], pwm[base + 1], pwm[base + 2], pwm[base + 3]];
            if self.send(
                "send torques",
                Message::SetTorque {
                    finger,
                    pwm: values,
                },
            )? {
                self.counters.torque_frames += 1;
            }
        }
        Ok(())
    }

    /// Wait (blocking, for session start only) for a frame matching `want`.
    fn wait_for<C: Clock, T>(
        &mut self,
        clock: &C,
        what: &'static str,
        timeout_ns: u64,
        mut want: impl FnMut(&mut Self, Message) -> Option<T>,
    ) -> Result<T, B> {
        let deadline = clock.now_ns().saturating_add(timeout_ns);
        loop {
            loop {
                match self.bus.receive() {
                    Ok(frame) => match decode(&frame) {
                        Ok((message, _)) => {
                            if let Some(found) = want(self, message) {
                                return Ok(found);
                            }
                        }
                        Err(_) => self.counters.decode_errors += 1,
                    },
                    Err(nb::Error::WouldBlock) => break,
                    Err(nb::Error::Other(error)) => {
                        return Err(AllegroError::Bus { step: what, error });
                    }
                }
            }
            let now = clock.now_ns();
            if now >= deadline {
                return Err(AllegroError::NoReply {
                    what,
                    timeout_ms: timeout_ns / 1_000_000,
                });
            }
            let remaining = Duration::from_nanos((deadline - now).min(5_000_000));
            self.bus
                .wait_for_frame(remaining)
                .map_err(|error| AllegroError::Bus { step: what, error })?;
        }
    }

    /// Start a session (see the module docs).
    pub fn start<C: Clock>(&mut self, clock: &C) -> Result<SessionInfo, B> {
        for _ in 0..100 {
            match self.bus.receive() {
                Ok(_) => {}
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(error)) => {
                    return Err(AllegroError::Bus {
                        step: "flush",
                        error,
                    });
                }
            }
        }
        self.send("servo off", Message::SystemOff)?;
        let timeout_ns = (self.config.reply_timeout_s * 1e9) as u64;
        self.send("request hand info", Message::RequestHandInfo)?;
        let hand_info = match self.wait_for(clock, "hand info", timeout_ns, |_, m| match m {
            Message::HandInfo(info) => Some(info),
            _ => None,
        }) {
            Ok(info) => Some(info),
            Err(AllegroError::NoReply { .. }) if !self.config.require_hand_info => None,
            Err(e) => return Err(e),
        };
        self.send("request serial", Message::RequestSerial)?;
        let serial = match self.wait_for(clock, "serial", timeout_ns, |_, m| match m {
            Message::Serial(chars) => Some(chars),
            _ => None,
        }) {
            Ok(chars) => Some(chars),
            Err(AllegroError::NoReply { .. }) if !self.config.require_hand_info => None,
            Err(e) => return Err(e),
        };
        let period = self.config.period_ms;
        self.send(
            "set period",
            Message::SetPeriod {
                position_ms: period,
                imu_ms: 0,
                temperature_ms: 0,
            },
        )?;
        self.send("servo on", Message::SystemOn)?;
        self.assembler.clear();
        self.pd.reset();
        self.fault = None;
        let stream_timeout = timeout_ns.max(20 * self.config.period_ns());
        let position = self.wait_for(
            clock,
            "first position set",
            stream_timeout,
            |driver, m| match m {
                Message::FingerPose { finger, counts } => driver.assembler.add(finger, counts),
                _ => None,
            },
        )?;
        let now = clock.now_ns();
        self.target = position;
        self.set_target(&position)?;
        // The watchdog arms on the first set `poll` sees: `poll` may run on another clock
        // than the one given here (the runtime's CLOCK_MONOTONIC, a test's).
        self.last_set_ns = None;
        self.state = AllegroState {
            position_rad: position,
            timestamp_ns: now,
            ..AllegroState::default()
        };
        self.pd.update(&self.config, &position, 0.0, &self.target);
        Ok(SessionInfo {
            hand_info,
            serial,
            state: self.state,
        })
    }

    /// Ask the hand who and where it is, without changing its servo or stream state:
    /// hand info, serial, each finger's position and temperatures (remote requests).
    pub fn query<C: Clock>(&mut self, clock: &C) -> Result<HandQuery, B> {
        let timeout_ns = (self.config.reply_timeout_s * 1e9) as u64;
        self.send("request hand info", Message::RequestHandInfo)?;
        let hand_info = self.wait_for(clock, "hand info", timeout_ns, |_, m| match m {
            Message::HandInfo(info) => Some(info),
            _ => None,
        })?;
        self.send("request serial", Message::RequestSerial)?;
        let serial = self.wait_for(clock, "serial", timeout_ns, |_, m| match m {
            Message::Serial(chars) => Some(chars),
            _ => None,
        })?;
        let mut position_rad = [0.0; JOINT_COUNT];
        let mut temperature_c = [0u8; JOINT_COUNT];
        for finger in Finger::ALL {
            let base = usize::from(finger.index()) * 4;
            self.send(
                "request finger position",
                Message::RequestFingerPose(finger),
            )?;
            let counts = self.wait_for(clock, "finger position", timeout_ns, |_, m| match m {
                Message::FingerPose { finger: f, counts } if f == finger => Some(counts),
                _ => None,
            })?;
            self.send("request temperature", Message::RequestTemperature(finger))?;
            let celsius = self.wait_for(clock, "temperature", timeout_ns, |_, m| match m {
                Message::Temperature { finger: f, celsius } if f == finger => Some(celsius),
                _ => None,
            })?;
            for j in 0..4 {
                if let (Some(p), Some(t), Some(c), Some(&k)) = (
                    position_rad.get_mut(base + j),
                    temperature_c.get_mut(base + j),
                    counts.get(j),
                    celsius.get(j),
                ) {
                    *p = super::units::counts_to_rad(*c);
                    *t = k;
                }
            }
        }
        Ok(HandQuery {
            hand_info,
            serial,
            position_rad,
            temperature_c,
        })
    }

    /// Stop the session: stop the stream and switch the servos off.
    pub fn stop(&mut self) -> Result<(), B> {
        self.send(
            "stop stream",
            Message::SetPeriod {
                position_ms: 0,
                imu_ms: 0,
                temperature_ms: 0,
            },
        )?;
        self.send("servo off", Message::SystemOff)?;
        Ok(())
    }

    /// Handle received frames, run the PD law on each complete set, check the watchdog.
    /// Returns the state when a new complete set arrived. Never blocks.
    pub fn poll(&mut self, now_ns: u64) -> Result<Option<AllegroState>, B> {
        let mut newest = None;
        for _ in 0..MAX_FRAMES_PER_POLL {
            let frame = match self.bus.receive() {
                Ok(frame) => frame,
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(error)) => {
                    return Err(AllegroError::Bus {
                        step: "receive",
                        error,
                    });
                }
            };
            if frame.is_remote_frame() {
                continue;
            }
            let (finger, counts) = match decode(&frame) {
                Ok((Message::FingerPose { finger, counts }, _)) => (finger, counts),
                Ok(_) => continue,
                Err(_) => {
                    self.counters.decode_errors += 1;
                    continue;
                }
            };
            if let Some(position) = self.assembler.add(finger, counts) {
                self.counters.position_sets += 1;
                self.on_position_set(now_ns, &position)?;
                newest = Some(self.state);
            }
        }
        self.check_watchdog(now_ns)?;
        Ok(newest)
    }

    fn on_position_set(&mut self, now_ns: u64, position: &[f64; JOINT_COUNT]) -> Result<(), B> {
        let period_ns = self.config.period_ns();
        let periods = match self.last_set_ns {
            Some(last) => ((now_ns.saturating_sub(last) + period_ns / 2) / period_ns).max(1),
            None => 0,
        };
        self.last_set_ns = Some(now_ns);
        let dt_s = periods as f64 * f64::from(self.config.period_ms) * 1e-3;
        let pwm = self.pd.update(&self.config, position, dt_s, &self.target);
        self.state = AllegroState {
            position_rad: *position,
            velocity_rad_s: *self.pd.velocity(),
            command_pwm: if self.fault.is_some() {
                self.last_torque
            } else {
                pwm
            },
            timestamp_ns: now_ns,
        };
        if self.fault.is_none() {
            self.last_torque = pwm;
            self.send_torques(&pwm)?;
        }
        Ok(())
    }

    fn check_watchdog(&mut self, now_ns: u64) -> Result<(), B> {
        let period_ns = self.config.period_ns();
        if self.fault.is_some() {
            if now_ns.saturating_sub(self.last_safe_action_ns) >= period_ns {
                self.apply_safe_action(now_ns)?;
            }
            return Ok(());
        }
        let Some(last) = self.last_set_ns else {
            return Ok(());
        };
        let silent = now_ns.saturating_sub(last);
        let limit = u64::from(self.config.watchdog_periods) * period_ns;
        if silent <= limit {
            return Ok(());
        }
        self.fault = Some(AllegroFault::Watchdog);
        self.counters.watchdog_trips += 1;
        self.apply_safe_action(now_ns)?;
        Err(AllegroError::Watchdog {
            silent_ms: silent / 1_000_000,
            periods: self.config.watchdog_periods,
            action: self.config.safe_action,
        })
    }

    fn apply_safe_action(&mut self, now_ns: u64) -> Result<(), B> {
        self.last_safe_action_ns = now_ns;
        match self.config.safe_action {
            SafeAction::HoldLast => {
                let hold = self.last_torque;
                self.send_torques(&hold)
            }
            SafeAction::ZeroTorque => {
                self.last_torque = [0; JOINT_COUNT];
                self.send_torques(&[0; JOINT_COUNT])
            }
            SafeAction::ServoOff => self.send("servo off", Message::SystemOff).map(|_| ()),
        }
    }
}
