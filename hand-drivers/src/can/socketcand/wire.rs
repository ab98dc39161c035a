//! socketcand ASCII messages: formatting and parsing in both directions, and a splitter
//! that cuts a TCP byte stream into `< ... >` messages (see the diagrams in
//! [`super`]).
//!
//! Parsers never panic on any input; a malformed message is a [`WireError`] whose text
//! the server sends back inside `< error ... >`.

use std::prelude::rust_2024::*;

use core::time::Duration;

use crate::can::{CanFrame, ExtendedId, Frame, Id, StandardId, raw_id};

/// The longest message accepted; longer input without a closing `>` is discarded.
pub const MAX_MESSAGE_LEN: usize = 256;

/// A malformed socketcand message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum WireError {
    /// Not of the form `< ... >`.
    #[error("not a socketcand message (expected one in angle brackets): {0:?}")]
    NotAMessage(String),
    /// `< >`.
    #[error("empty message")]
    Empty,
    /// A command this server does not implement.
    #[error("unknown command {0:?}")]
    UnknownCommand(String),
    /// Wrong number of arguments.
    #[error("{command}: expected {expected} arguments, got {got}")]
    Arity {
        /// The command.
        command: &'static str,
        /// What it takes.
        expected: &'static str,
        /// What it got.
        got: usize,
    },
    /// An identifier that is not 1-3 hex digits up to 7FF or exactly 8 up to 1FFFFFFF.
    #[error(
        "bad CAN ID {0:?} (hex; exactly 8 digits up to 1FFFFFFF for an extended ID, otherwise up to 7FF)"
    )]
    BadId(String),
    /// A DLC that is not decimal 0 to 8.
    #[error("bad DLC {0:?} (decimal 0 to 8)")]
    BadDlc(String),
    /// A data byte that is not one or two hex digits.
    #[error("bad data byte {0:?} (one or two hex digits)")]
    BadByte(String),
    /// The DLC does not match the number of data bytes.
    #[error("DLC {dlc} but {bytes} data bytes")]
    DlcMismatch {
        /// The DLC given.
        dlc: usize,
        /// The bytes given.
        bytes: usize,
    },
    /// A timestamp that is not `seconds.fraction`.
    #[error("bad timestamp {0:?} (expected seconds.microseconds)")]
    BadTimestamp(String),
    /// Frame data that is not up to 8 bytes of unspaced hex pairs.
    #[error("bad frame data {0:?} (up to 8 bytes as unspaced hex pairs)")]
    BadData(String),
    /// No closing `>` within [`MAX_MESSAGE_LEN`] bytes.
    #[error("message longer than {MAX_MESSAGE_LEN} bytes without a closing angle bracket")]
    TooLong,
    /// Bytes other than printable ASCII and whitespace.
    #[error("message is not ASCII text")]
    NotText,
}

/// A client-to-server command understood by [`super::SocketcandServer`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command<'a> {
    /// `< open NAME >`.
    Open(&'a str),
    /// `< rawmode >`.
    RawMode,
    /// `< echo >`.
    Echo,
    /// `< send ID DLC b0 … >` (a data frame) or `< sendrtr ID DLC >` (a remote frame).
    Send(CanFrame),
}

/// A server-to-client message as seen by [`super::SocketcandClient`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ServerMessage<'a> {
    /// `< hi >`.
    Hi,
    /// `< ok >`.
    Ok,
    /// `< echo >`.
    Echo,
    /// `< frame ID SEC.USEC DATA >`; `timestamp` is since the Unix epoch.
    Frame {
        /// The frame.
        frame: CanFrame,
        /// Receive time since the Unix epoch, microsecond resolution.
        timestamp: Duration,
    },
    /// `< error … >`: a bus error frame or a refused command; the text inside.
    Error(&'a str),
    /// Anything else (`fdframe`, statistics, …): the text inside.
    Other(&'a str),
}

/// Keep error payloads short and free of `<`/`>`.
fn clip(token: &str) -> String {
    token.chars().take(24).collect()
}

fn inner(msg: &str) -> Result<&str, WireError> {
    msg.trim()
        .strip_prefix('<')
        .and_then(|s| s.strip_suffix('>'))
        .map(str::trim)
        .ok_or_else(|| WireError::NotAMessage(clip(msg)))
}

fn hex_value(token: &str, max_digits: usize) -> Option<u32> {
    if token.is_empty() || token.len() > max_digits || !token.bytes().all(|b| b.is_ascii_hexdigit())
    {
        return None;
    }
    u32::from_str_radix(token, 16).ok()
}

fn parse_id(token: &str) -> Result<Id, WireError> {
    let bad = || WireError::BadId(clip(token));
    let value = hex_value(token, 8).ok_or_else(bad)?;
    if token.len() == 8 {
        ExtendedId::new(value).map(Id::Extended).ok_or_else(bad)
    } else {
        u16::try_from(value)
            .ok()
            .and_then(StandardId::new)
            .map(Id::Standard)
            .ok_or_else(bad)
    }
}

fn parse_dlc(token: &str) -> Result<usize, WireError> {
    token
        .parse::<u8>()
        .ok()
        .filter(|&d| d <= 8 && token.len() <= 2)
        .map(usize::from)
        .ok_or_else(|| WireError::BadDlc(clip(token)))
}

/// Parse one client command (server side).
pub fn parse_command(msg: &str) -> Result<Command<'_>, WireError> {
    let mut tokens = inner(msg)?.split_ascii_whitespace();
    let name = tokens.next().ok_or(WireError::Empty)?;
    let args: heapless::Vec<&str, 12> = tokens.by_ref().take(12).collect();
    let got = args.len() + tokens.count();
    let arity = |command, expected| WireError::Arity {
        command,
        expected,
        got,
    };
    match name {
        "open" => match args.as_slice() {
            [bus] => Ok(Command::Open(bus)),
            _ => Err(arity("open", "1 (the bus name)")),
        },
        "rawmode" if got == 0 => Ok(Command::RawMode),
        "rawmode" => Err(arity("rawmode", "no")),
        "echo" if got == 0 => Ok(Command::Echo),
        "echo" => Err(arity("echo", "no")),
        "send" => {
            let [id, dlc, bytes @ ..] = args.as_slice() else {
                return Err(arity("send", "ID, DLC and DLC data bytes as"));
            };
            let (id, dlc) = (parse_id(id)?, parse_dlc(dlc)?);
            if got - 2 != dlc {
                return Err(WireError::DlcMismatch {
                    dlc,
                    bytes: got - 2,
                });
            }
            let mut data = [0u8; 8];
            for (slot, token) in data.iter_mut().zip(bytes) {
                *slot = hex_value(token, 2)
                    .and_then(|v| u8::try_from(v).ok())
                    .ok_or_else(|| WireError::BadByte(clip(token)))?;
            }
            let frame = data.get(..dlc).and_then(|d| CanFrame::new(id, d));
            frame.map(Command::Send).ok_or(WireError::BadDlc(clip("")))
        }
        "sendrtr" => match args.as_slice() {
            [id, dlc] => {
                let frame = CanFrame::new_remote(parse_id(id)?, parse_dlc(dlc)?);
                frame.map(Command::Send).ok_or(WireError::BadDlc(clip(dlc)))
            }
            _ => Err(arity("sendrtr", "2 (ID and DLC)")),
        },
        other => Err(WireError::UnknownCommand(clip(other))),
    }
}

fn parse_timestamp(token: &str) -> Result<Duration, WireError> {
    let bad = || WireError::BadTimestamp(clip(token));
    let (secs, frac) = token.split_once('.').unwrap_or((token, ""));
    let digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if secs.is_empty() || secs.len() > 12 || frac.len() > 9 || !digits(secs) || !digits(frac) {
        return Err(bad());
    }
    let secs: u64 = secs.parse().map_err(|_| bad())?;
    let mut nanos = 0u32;
    for position in 0..9 {
        let digit = frac
            .as_bytes()
            .get(position)
            .map_or(0, |b| u32::from(b - b'0'));
        nanos = nanos * 10 + digit;
    }
    Ok(Duration::new(secs, nanos))
}

fn parse_data(token: &str) -> Result<heapless::Vec<u8, 8>, WireError> {
    let bad = || WireError::BadData(clip(token));
    if !token.len().is_multiple_of(2) || token.len() > 16 {
        return Err(bad());
    }
    let mut data = heapless::Vec::new();
    for pair in token.as_bytes().chunks(2) {
        let text = core::str::from_utf8(pair).map_err(|_| bad())?;
        let byte = hex_value(text, 2).and_then(|v| u8::try_from(v).ok());
        data.push(byte.ok_or_else(bad)?).map_err(|_| bad())?;
    }
    Ok(data)
}

/// Parse one server message (client side).
pub fn parse_server_message(msg: &str) -> Result<ServerMessage<'_>, WireError> {
    let body = inner(msg)?;
    let mut tokens = body.split_ascii_whitespace();
    let name = tokens.next().ok_or(WireError::Empty)?;
    let rest = body.get(name.len()..).unwrap_or("").trim();
    match name {
        "hi" if rest.is_empty() => Ok(ServerMessage::Hi),
        "ok" if rest.is_empty() => Ok(ServerMessage::Ok),
        "echo" if rest.is_empty() => Ok(ServerMessage::Echo),
        "error" => Ok(ServerMessage::Error(rest)),
        "frame" => {
            let args: heapless::Vec<&str, 3> = tokens.by_ref().take(3).collect();
            let got = args.len() + tokens.count();
            let (id, timestamp, data) = match args.as_slice() {
                [id, ts] if got == 2 => (id, ts, ""),
                [id, ts, data] if got == 3 => (id, ts, *data),
                _ => {
                    return Err(WireError::Arity {
                        command: "frame",
                        expected: "ID, timestamp and data as",
                        got,
                    });
                }
            };
            let id = parse_id(id)?;
            let timestamp = parse_timestamp(timestamp)?;
            let data = parse_data(data)?;
            let frame = CanFrame::new(id, &data).ok_or_else(|| WireError::BadData(clip("")))?;
            Ok(ServerMessage::Frame { frame, timestamp })
        }
        _ => Ok(ServerMessage::Other(body)),
    }
}

const HEX: &[u8; 16] = b"0123456789ABCDEF";

fn push_hex(out: &mut String, value: u32, digits: u32) {
    for shift in (0..digits).rev() {
        let nibble = (value >> (shift * 4)) & 0xF;
        out.push(char::from(
            HEX.get(nibble as usize).copied().unwrap_or(b'0'),
        ));
    }
}

fn push_id(out: &mut String, id: &Id) {
    match id {
        Id::Standard(_) => push_hex(out, raw_id(id), 3),
        Id::Extended(_) => push_hex(out, raw_id(id), 8),
    }
}

fn push_decimal(out: &mut String, value: u64, min_digits: usize) {
    let mut digits = [b'0'; 20];
    let mut n = value;
    let mut len = 0;
    while (n > 0 || len < min_digits) && len < digits.len() {
        if let Some(d) = digits.get_mut(len) {
            *d = b'0' + (n % 10) as u8;
        }
        n /= 10;
        len += 1;
    }
    for d in digits.iter().take(len).rev() {
        out.push(char::from(*d));
    }
}

/// Append `< frame ID SEC.USEC DATA >` (socketcand raw mode, server side): ID `%03X`
/// or `%08X`, data as unspaced uppercase hex, so DLC 0 leaves two spaces before `>`.
/// The caller skips remote frames (socketcand does not forward them).
pub fn write_frame<F: Frame>(out: &mut String, frame: &F, timestamp: Duration) {
    out.push_str("< frame ");
    push_id(out, &frame.id());
    out.push(' ');
    push_decimal(out, timestamp.as_secs(), 1);
    out.push('.');
    push_decimal(out, u64::from(timestamp.subsec_micros()), 6);
    out.push(' ');
    for byte in frame.data() {
        push_hex(out, u32::from(*byte), 2);
    }
    out.push_str(" >");
}

/// Append `< send ID DLC b0 b1 … >` for a data frame or `< sendrtr ID DLC >` for a
/// remote frame (client side; `sendrtr` in raw mode is a dexmulti extension).
pub fn write_send<F: Frame>(out: &mut String, frame: &F) {
    out.push_str(if frame.is_remote_frame() {
        "< sendrtr "
    } else {
        "< send "
    });
    push_id(out, &frame.id());
    out.push(' ');
    push_decimal(out, frame.dlc() as u64, 1);
    if !frame.is_remote_frame() {
        for byte in frame.data() {
            out.push(' ');
            push_hex(out, u32::from(*byte), 2);
        }
    }
    out.push_str(" >");
}

/// Append `< error TEXT >`, with `<` and `>` in `text` written as `[` and `]` so that
/// framing survives (messages meant for the wire avoid them).
pub fn write_error(out: &mut String, text: &str) {
    out.push_str("< error ");
    out.extend(text.chars().map(|c| match c {
        '<' => '[',
        '>' => ']',
        c if c.is_ascii_graphic() || c == ' ' => c,
        _ => '?',
    }));
    out.push_str(" >");
}

/// Cuts a byte stream into `< ... >` messages, across any split of the reads.
///
/// Like socketcand, bytes before a `<` are discarded and a message runs to the first
/// `>`.
#[derive(Debug, Default)]
pub struct MessageSplitter {
    buf: Vec<u8>,
}

impl MessageSplitter {
    /// An empty splitter.
    pub fn new() -> Self {
        Self::default()
    }

    /// Append received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete message, if there is one.
    pub fn next_message(&mut self) -> Option<Result<String, WireError>> {
        let Some(start) = self.buf.iter().position(|&b| b == b'<') else {
            self.buf.clear();
            return None;
        };
        self.buf.drain(..start);
        let Some(end) = self.buf.iter().position(|&b| b == b'>') else {
            if self.buf.len() > MAX_MESSAGE_LEN {
                self.buf.clear();
                return Some(Err(WireError::TooLong));
            }
            return None;
        };
        let message: Vec<u8> = self.buf.drain(..=end).collect();
        if message.len() > MAX_MESSAGE_LEN {
            return Some(Err(WireError::TooLong));
        }
        if !message
            .iter()
            .all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace())
        {
            return Some(Err(WireError::NotText));
        }
        Some(String::from_utf8(message).map_err(|_| WireError::NotText))
    }
}
