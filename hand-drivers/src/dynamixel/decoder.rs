//! Streaming decoder: bytes in (any split, any concatenation, garbage between), packets
//! out.
//!
//! The decoder owns a fixed buffer of `N` bytes (the longest packet it accepts). Feed it
//! with [`Decoder::push`] and drain it with [`Decoder::next_packet`] until that returns
//! `None`. It never allocates and never panics, whatever the input:
//!
//! * bytes before a header are dropped and counted ([`Decoder::skipped_bytes`]);
//! * a header followed by an impossible length, a complete packet with a wrong CRC, or
//!   an incomplete packet interrupted by a new header is reported once as a
//!   [`DecodeError`], after which the decoder resynchronises on the next header;
//! * a complete packet is checked (CRC over the stuffed bytes), unstuffed and returned
//!   borrowing the decoder, so nothing is copied twice.

use super::error::DecodeError;
use super::status::StatusError;
use super::stuffing::destuff_into;
use super::{HEADER, Instruction, MAX_PACKET_LEN, PREFIX_LEN, crc};

/// An instruction packet (controller to device).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InstructionPacket<'a> {
    /// Destination ID (254 = broadcast).
    pub id: u8,
    /// Raw instruction code (see [`Instruction::from_code`]).
    pub instruction: u8,
    /// Parameters, unstuffed.
    pub params: &'a [u8],
}

/// A status packet (device to controller).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StatusPacket<'a> {
    /// Source ID (254 for a combined Fast Sync/Bulk Read reply).
    pub id: u8,
    /// The error byte.
    pub error: StatusError,
    /// Parameters after the error byte, unstuffed.
    pub params: &'a [u8],
}

/// A decoded packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Packet<'a> {
    /// From a controller.
    Instruction(InstructionPacket<'a>),
    /// From a device.
    Status(StatusPacket<'a>),
}

/// What a decoded packet is, without borrowing its parameters (see
/// [`Decoder::last_params`]). Lets a caller loop over frames and keep only the one it
/// wants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// An instruction packet.
    Instruction {
        /// Destination ID.
        id: u8,
        /// Raw instruction code.
        instruction: u8,
    },
    /// A status packet.
    Status {
        /// Source ID.
        id: u8,
        /// Error byte.
        error: StatusError,
    },
}

impl Frame {
    /// The packet's ID byte.
    pub fn id(&self) -> u8 {
        match *self {
            Self::Instruction { id, .. } | Self::Status { id, .. } => id,
        }
    }
}

/// Streaming packet decoder with a fixed `N`-byte buffer.
#[derive(Debug, Clone)]
pub struct Decoder<const N: usize = MAX_PACKET_LEN> {
    buf: [u8; N],
    len: usize,
    consume: usize,
    body: [u8; N],
    /// Start and end of the last frame's parameters in `body`.
    params: (usize, usize),
    skipped: u64,
}

impl<const N: usize> Default for Decoder<N> {
    fn default() -> Self {
        Self::new()
    }
}

fn find_header(bytes: &[u8]) -> Option<usize> {
    bytes.windows(HEADER.len()).position(|w| w == HEADER)
}

/// How many bytes at the end of `bytes` could be the start of a header.
fn header_prefix_at_end(bytes: &[u8]) -> usize {
    (1..HEADER.len())
        .rev()
        .find(|&k| bytes.len() >= k && bytes.ends_with(HEADER.get(..k).unwrap_or(&[])))
        .unwrap_or(0)
}

impl<const N: usize> Decoder<N> {
    /// An empty decoder.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            consume: 0,
            body: [0; N],
            params: (0, 0),
            skipped: 0,
        }
    }

    /// Drop everything buffered (for example before a new request).
    pub fn reset(&mut self) {
        self.len = 0;
        self.consume = 0;
    }

    /// Bytes dropped so far because they were not part of a packet.
    pub fn skipped_bytes(&self) -> u64 {
        self.skipped
    }

    /// Bytes currently buffered.
    pub fn buffered(&self) -> usize {
        self.len.saturating_sub(self.consume)
    }

    /// Append received bytes; returns how many were taken (fewer than given only when the
    /// buffer is full: drain with [`next_packet`](Self::next_packet), then push the rest).
    pub fn push(&mut self, bytes: &[u8]) -> usize {
        self.apply_consume();
        let free = N.saturating_sub(self.len);
        let take = free.min(bytes.len());
        if let (Some(dst), Some(src)) = (
            self.buf.get_mut(self.len..self.len + take),
            bytes.get(..take),
        ) {
            dst.copy_from_slice(src);
            self.len += take;
            take
        } else {
            0
        }
    }

    fn apply_consume(&mut self) {
        let n = core::mem::take(&mut self.consume);
        self.drop_front(n);
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    fn skip(&mut self, n: usize) {
        self.skipped += n as u64;
        self.drop_front(n);
    }

    /// The next complete packet, an error for a damaged one, or `None` when more bytes are
    /// needed.
    pub fn next_packet(&mut self) -> Option<Result<Packet<'_>, DecodeError>> {
        match self.next_frame()? {
            Ok(frame) => Some(Ok(self.packet_of(frame))),
            Err(error) => Some(Err(error)),
        }
    }

    /// Like [`next_packet`](Self::next_packet), but returns the frame's kind only; its
    /// parameters stay available through [`last_params`](Self::last_params) until the
    /// next call that feeds or drains the decoder.
    pub fn next_frame(&mut self) -> Option<Result<Frame, DecodeError>> {
        self.apply_consume();
        self.params = (0, 0);
        let total = match self.frame() {
            Some(Ok(total)) => total,
            Some(Err(error)) => return Some(Err(error)),
            None => return None,
        };
        self.consume = total;
        let (Some(&id), Some(wire_body)) = (self.buf.get(4), self.buf.get(PREFIX_LEN..total - 2))
        else {
            return None;
        };
        let body_len = destuff_into(wire_body, &mut self.body)?;
        let &instruction = self.body.first()?;
        if instruction == Instruction::Status.code() {
            let Some(&error) = self.body.get(1).filter(|_| body_len >= 2) else {
                return Some(Err(DecodeError::MissingErrorByte { id }));
            };
            self.params = (2, body_len);
            return Some(Ok(Frame::Status {
                id,
                error: StatusError(error),
            }));
        }
        self.params = (1, body_len);
        Some(Ok(Frame::Instruction { id, instruction }))
    }

    /// Parameters of the frame last returned by [`next_frame`](Self::next_frame).
    pub fn last_params(&self) -> &[u8] {
        self.body.get(self.params.0..self.params.1).unwrap_or(&[])
    }

    /// The frame last returned by [`next_frame`](Self::next_frame) as a packet.
    pub fn packet_of(&self, frame: Frame) -> Packet<'_> {
        let params = self.last_params();
        match frame {
            Frame::Instruction { id, instruction } => Packet::Instruction(InstructionPacket {
                id,
                instruction,
                params,
            }),
            Frame::Status { id, error } => Packet::Status(StatusPacket { id, error, params }),
        }
    }

    /// Find the next complete, CRC-checked packet at the front of the buffer and return
    /// its length on the wire.
    fn frame(&mut self) -> Option<Result<usize, DecodeError>> {
        let data = self.buf.get(..self.len)?;
        match find_header(data) {
            Some(0) => {}
            Some(offset) => self.skip(offset),
            None => {
                let keep = header_prefix_at_end(data);
                self.skip(self.len - keep);
                return None;
            }
        }
        if self.len < PREFIX_LEN {
            return None;
        }
        let prefix = self.buf.get(..PREFIX_LEN)?;
        let id = prefix[4];
        let length = u16::from_le_bytes([prefix[5], prefix[6]]);
        let total = PREFIX_LEN + usize::from(length);
        // INST + CRC is the shortest body.
        if length < 3 || total > N {
            self.skip(1);
            return Some(Err(DecodeError::BadLength {
                length,
                capacity: N,
            }));
        }
        if self.len < total {
            // A stuffed body never contains a header, so a header wholly inside the
            // body means this packet was cut off.
            let body_end = self.len.min(total - 2);
            let body = self.buf.get(PREFIX_LEN..body_end).unwrap_or(&[]);
            if let Some(offset) = find_header(body) {
                self.skip(PREFIX_LEN + offset);
                return Some(Err(DecodeError::BadLength {
                    length,
                    capacity: N,
                }));
            }
            return None;
        }
        let checked = self.buf.get(..total - 2)?;
        let computed = crc::crc16(checked);
        let crc_bytes = self.buf.get(total - 2..total)?;
        let received = u16::from_le_bytes([crc_bytes[0], crc_bytes[1]]);
        if computed != received {
            self.skip(1);
            return Some(Err(DecodeError::Crc {
                id,
                received,
                computed,
            }));
        }
        Some(Ok(total))
    }
}

#[cfg(test)]
#[path = "decoder_tests.rs"]
mod tests;
