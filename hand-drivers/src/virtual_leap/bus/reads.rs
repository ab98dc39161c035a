//! The virtual bus's reads: Read, and Sync/Bulk Read with their Fast variants (one
//! status per motor in request order, or one combined status that needs every motor).

use std::prelude::rust_2024::*;

use super::{Reply, VirtualLeapBus, request_error_kind, status_byte};
use crate::dynamixel::instructions::{self as inst, bulk_read::BulkReadEntry, fast_sync_read};
use crate::dynamixel::{BROADCAST_ID, Instruction, InstructionPacket};

impl VirtualLeapBus {
    pub(super) fn read(&mut self, packet: &InstructionPacket<'_>, out: &mut Vec<Reply>) {
        if packet.id == BROADCAST_ID {
            return;
        }
        let Some(i) = self.listening_index(packet.id) else {
            return;
        };
        if self
            .motors
            .get(i)
            .is_some_and(|m| m.status_return_level() < 1)
        {
            return;
        }
        match inst::read::parse_request(packet.params) {
            Ok(req) => {
                let mut data = Vec::new();
                let result = self
                    .motors
                    .get(i)
                    .map(|m| m.read(req.address, req.length, &mut data));
                match result {
                    Some(Ok(())) => self.status(out, i, None, &data),
                    Some(Err(kind)) => self.status(out, i, Some(kind), &[]),
                    None => {}
                }
            }
            Err(e) => self.status(out, i, Some(request_error_kind(e)), &[]),
        }
    }

    pub(super) fn sync_read(
        &mut self,
        packet: &InstructionPacket<'_>,
        instruction: Instruction,
        out: &mut Vec<Reply>,
    ) {
        let Ok(req) = inst::sync_read::parse_request(packet.params) else {
            return;
        };
        let entries: Vec<BulkReadEntry> = req
            .ids
            .iter()
            .map(|&id| BulkReadEntry {
                id,
                address: req.address,
                length: req.length,
            })
            .collect();
        self.multi_read(&entries, instruction == Instruction::FastSyncRead, out);
    }

    pub(super) fn bulk_read(
        &mut self,
        packet: &InstructionPacket<'_>,
        instruction: Instruction,
        out: &mut Vec<Reply>,
    ) {
        let Ok(req) = inst::bulk_read::parse_request(packet.params) else {
            return;
        };
        let entries: Vec<BulkReadEntry> = req.entries().collect();
        self.multi_read(&entries, instruction == Instruction::FastBulkRead, out);
    }

    pub(super) fn multi_read(
        &mut self,
        entries: &[BulkReadEntry],
        combined: bool,
        out: &mut Vec<Reply>,
    ) {
        // (error byte, id, data, return delay) per answering motor, in request order.
        let mut blocks: Vec<(u8, u8, Vec<u8>, u64)> = Vec::new();
        for entry in entries {
            let Some(i) = self.listening_index(entry.id) else {
                break;
            };
            let Some(m) = self.motors.get(i) else { break };
            if m.status_return_level() < 1 {
                break;
            }
            let mut data = Vec::new();
            let kind = m.read(entry.address, entry.length, &mut data).err();
            data.resize(usize::from(entry.length), 0);
            blocks.push((status_byte(kind, m), entry.id, data, m.return_delay_us()));
        }
        if !combined {
            for (error, id, data, delay) in blocks {
                let mut buf = vec![0u8; 16 + data.len() * 2];
                if let Ok(n) = inst::encode_status(&mut buf, id, error, &data) {
                    buf.truncate(n);
                    self.push_reply(out, id, delay, buf);
                }
            }
            return;
        }
        let muted = blocks
            .iter()
            .any(|(_, id, _, _)| self.faults.muted.contains(*id));
        if blocks.len() != entries.len() || muted {
            self.stats.dropped += u64::from(muted);
            return;
        }
        let total: usize = blocks.iter().map(|(_, _, d, _)| d.len() + 4).sum();
        let mut buf = vec![0u8; 16 + total * 2];
        let delay = blocks.first().map_or(0, |b| b.3);
        let iter = blocks.iter().map(|(e, id, d, _)| (*e, *id, d.as_slice()));
        if let Ok(n) = fast_sync_read::encode_reply(&mut buf, iter) {
            buf.truncate(n);
            self.push_reply(out, BROADCAST_ID, delay, buf);
        }
    }
}
