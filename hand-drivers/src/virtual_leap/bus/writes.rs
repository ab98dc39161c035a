//! The virtual bus's writes: Write and Reg Write, instructions run on one motor or on
//! every motor (broadcast), Reboot, and Sync/Bulk Write (never answered).

use std::prelude::rust_2024::*;

use super::super::motor::VirtualMotor;
use super::{Reply, VirtualLeapBus, request_error_kind};
use crate::dynamixel::instructions as inst;
use crate::dynamixel::{BROADCAST_ID, Instruction, InstructionPacket, StatusErrorKind};

impl VirtualLeapBus {
    pub(super) fn write(
        &mut self,
        packet: &InstructionPacket<'_>,
        instruction: Instruction,
        out: &mut Vec<Reply>,
    ) {
        let req = match inst::write::parse_request(packet.params) {
            Ok(req) => req,
            Err(e) => return self.unicast_error(packet.id, request_error_kind(e), out),
        };
        self.for_each_target(packet.id, out, |m| match instruction {
            Instruction::RegWrite => m.register(req.address, req.data),
            _ => m.write(req.address, req.data),
        });
    }

    /// Run `f` on the addressed motor (or every motor for broadcast) and acknowledge a
    /// unicast at Status Return Level 2.
    pub(super) fn for_each_target(
        &mut self,
        id: u8,
        out: &mut Vec<Reply>,
        mut f: impl FnMut(&mut VirtualMotor) -> Result<(), StatusErrorKind>,
    ) {
        if id == BROADCAST_ID {
            let hearing: Vec<usize> = (0..self.motors.len())
                .filter(|&i| self.motors.get(i).is_some_and(|m| self.hears(m)))
                .collect();
            for i in hearing {
                if let Some(m) = self.motors.get_mut(i) {
                    f(m).ok();
                }
            }
            return;
        }
        let Some(i) = self.listening_index(id) else {
            return;
        };
        let Some(m) = self.motors.get_mut(i) else {
            return;
        };
        let result = f(m);
        if m.status_return_level() >= 2 {
            self.status(out, i, result.err(), &[]);
        }
    }

    pub(super) fn reboot(&mut self, id: u8, out: &mut Vec<Reply>) {
        if id == BROADCAST_ID {
            self.for_each_target(id, out, |m| {
                m.reboot();
                Ok(())
            });
            return;
        }
        // The acknowledgement leaves before the motor goes quiet.
        let Some(i) = self.listening_index(id) else {
            return;
        };
        if self
            .motors
            .get(i)
            .is_some_and(|m| m.status_return_level() >= 2)
        {
            self.status(out, i, None, &[]);
        }
        if let Some(m) = self.motors.get_mut(i) {
            m.reboot();
        }
    }

    pub(super) fn sync_write(&mut self, packet: &InstructionPacket<'_>) {
        let Ok(req) = inst::sync_write::parse_request(packet.params) else {
            return;
        };
        for (id, data) in req.entries() {
            if let Some(i) = self.listening_index(id)
                && let Some(m) = self.motors.get_mut(i)
            {
                m.write(req.address, data).ok();
            }
        }
    }

    pub(super) fn bulk_write(&mut self, packet: &InstructionPacket<'_>) {
        let Ok(req) = inst::bulk_write::parse_request(packet.params) else {
            return;
        };
        for entry in req.entries() {
            if let Some(i) = self.listening_index(entry.id)
                && let Some(m) = self.motors.get_mut(i)
            {
                m.write(entry.address, entry.data).ok();
            }
        }
    }
}
