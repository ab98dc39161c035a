//! Reading a recording, leniently: everything up to the first damaged or incomplete record
//! is returned, with a report of where and why reading stopped.
//!
//! Records are framed by `mcap`'s streaming (sans-I/O) linear reader, with the record
//! length limited to the file's size. Chunks (from other tools: ours writes none) are
//! taken whole and their records framed here with every length checked (uncompressed
//! only: this build has no zstd/lz4), because the reader's own chunk path can be driven
//! into an arithmetic overflow by a damaged chunk (found by the fuzz target). Attachments
//! are parsed here for the same reason. Messages are grouped into frames by log time. A
//! message that does not decode is skipped and listed in [`Recording::problems`].

use std::collections::HashMap;
use std::path::Path;

use mcap::records::op;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::RecordingError;
use super::assemble::Assembler;
use super::model::{CameraInfo, Frame, TaskInfo};

/// How a recording ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Integrity {
    /// Closed properly (MCAP footer present).
    Complete,
    /// Every record is complete but the file was never closed (the recorder stopped
    /// between frames).
    NotClosed,
    /// Reading stopped inside or at a damaged record.
    Truncated {
        /// Byte offset of the first unreadable record.
        offset: u64,
        /// What the reader found.
        reason: String,
    },
}

/// Statistics of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelStats {
    /// Topic.
    pub topic: String,
    /// Schema name (`foxglove.PointCloud` ...), empty without a schema.
    pub schema: String,
    /// Message encoding (`protobuf`, `json`).
    pub encoding: String,
    /// Messages read.
    pub count: u64,
    /// Log time of the first and last message (ns).
    pub first_ns: u64,
    /// See `first_ns`.
    pub last_ns: u64,
    /// Largest interval between consecutive messages (ns) and where it starts.
    pub max_gap_ns: u64,
    /// Log time at the start of the largest gap (ns).
    pub max_gap_at_ns: u64,
}

/// A recording as read.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The task, when the recording has one (every dexmulti recording does).
    pub task: Option<TaskInfo>,
    /// The cell configuration attached to the recording.
    pub cell_config: Option<String>,
    /// Camera calibrations and poses.
    pub cameras: Vec<CameraInfo>,
    /// Frames in time order.
    pub frames: Vec<Frame>,
    /// Every channel, in order of appearance.
    pub channels: Vec<ChannelStats>,
    /// How the file ended.
    pub integrity: Integrity,
    /// Messages that did not decode (topic, sequence, reason), at most 100.
    pub problems: Vec<String>,
    /// Number of messages that did not decode.
    pub problem_count: usize,
    /// Messages read.
    pub messages: u64,
    /// File size (bytes).
    pub bytes: u64,
    /// The writing library named in the MCAP header.
    pub writer: String,
}

/// Reads a recording file.
pub fn read_recording(path: &Path) -> Result<Recording, RecordingError> {
    let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_recording(&bytes).map_err(|e| match e {
        RecordingError::NotMcap { .. } => RecordingError::NotMcap {
            path: path.to_path_buf(),
        },
        other => other,
    })
}

struct ChannelInfo {
    topic: String,
    stats: usize,
}

#[derive(Default)]
struct State {
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelInfo>,
    stats: Vec<ChannelStats>,
    assembler: Assembler,
    cell_config: Option<String>,
    messages: u64,
    writer: String,
    footer: bool,
}

/// A string of an MCAP record body: u32 length + UTF-8 bytes.
fn mcap_string(body: &[u8], at: &mut usize) -> Option<String> {
    let len = u32::from_le_bytes(body.get(*at..*at + 4)?.try_into().ok()?) as usize;
    let s = body.get(*at + 4..(*at + 4).checked_add(len)?)?;
    *at += 4 + len;
    String::from_utf8(s.to_vec()).ok()
}

/// The records of an uncompressed chunk, every length checked.
fn chunk_records(body: &[u8]) -> Result<Vec<(u8, &[u8])>, String> {
    let damaged = || "damaged chunk record".to_string();
    let mut at = 28; // start and end time, uncompressed size, uncompressed CRC
    let compression = mcap_string(body, &mut at).ok_or_else(damaged)?;
    let len = u64::from_le_bytes(
        body.get(at..at + 8)
            .and_then(|b| b.try_into().ok())
            .ok_or_else(damaged)?,
    );
    let start = at + 8;
    let end = usize::try_from(len)
        .ok()
        .and_then(|l| start.checked_add(l))
        .filter(|&e| e <= body.len())
        .ok_or_else(damaged)?;
    if !compression.is_empty() {
        return Err(format!(
            "a {compression:?}-compressed chunk: this build reads uncompressed MCAP only"
        ));
    }
    let crc = u32::from_le_bytes(
        body.get(24..28)
            .and_then(|b| b.try_into().ok())
            .ok_or_else(damaged)?,
    );
    let records = &body[start..end];
    if crc != 0 && crc32fast::hash(records) != crc {
        return Err("chunk CRC mismatch".into());
    }
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < records.len() {
        let head = records.get(pos..pos + 9).ok_or_else(damaged)?;
        let len = u64::from_le_bytes(head[1..9].try_into().map_err(|_| damaged())?);
        let from = pos + 9;
        let to = usize::try_from(len)
            .ok()
            .and_then(|l| from.checked_add(l))
            .filter(|&t| t <= records.len())
            .ok_or_else(damaged)?;
        out.push((head[0], &records[from..to]));
        pos = to;
    }
    Ok(out)
}

/// An attachment's name and data, parsed here with every length checked.
fn attachment(body: &[u8]) -> Option<(String, Vec<u8>)> {
    let mut at = 16; // log_time, create_time
    let name = mcap_string(body, &mut at)?;
    let _media_type = mcap_string(body, &mut at)?;
    let len = u64::from_le_bytes(body.get(at..at + 8)?.try_into().ok()?);
    let start = at + 8;
    let end = start.checked_add(usize::try_from(len).ok()?)?;
    Some((name, body.get(start..end)?.to_vec()))
}

impl State {
    fn record(&mut self, opcode: u8, body: &[u8]) -> Result<(), String> {
        if opcode == op::CHUNK {
            for (inner, data) in chunk_records(body)? {
                if inner != op::CHUNK {
                    self.record(inner, data)?;
                }
            }
            return Ok(());
        }
        if opcode == op::ATTACHMENT {
            let (name, data) = attachment(body).ok_or("damaged attachment record")?;
            if name == "cell.toml" {
                self.cell_config = Some(String::from_utf8_lossy(&data).into_owned());
            }
            return Ok(());
        }
        if !matches!(
            opcode,
            op::HEADER | op::FOOTER | op::SCHEMA | op::CHANNEL | op::MESSAGE
        ) {
            return Ok(());
        }
        let record = mcap::parse_record(opcode, body).map_err(|e| e.to_string())?;
        match record {
            mcap::records::Record::Header(h) => self.writer = h.library,
            mcap::records::Record::Footer(_) => self.footer = true,
            mcap::records::Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            mcap::records::Record::Channel(c) => {
                // The summary section repeats every channel record: one channel, counted once.
                if let Some(known) = self.channels.get(&c.id) {
                    if known.topic == c.topic {
                        return Ok(());
                    }
                    return Err(format!(
                        "channel {} is {:?} and again {:?}",
                        c.id, known.topic, c.topic
                    ));
                }
                let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.stats.push(ChannelStats {
                    topic: c.topic.clone(),
                    schema,
                    encoding: c.message_encoding.clone(),
                    count: 0,
                    first_ns: 0,
                    last_ns: 0,
                    max_gap_ns: 0,
                    max_gap_at_ns: 0,
                });
                self.channels.insert(
                    c.id,
                    ChannelInfo {
                        topic: c.topic,
                        stats: self.stats.len() - 1,
                    },
                );
            }
            mcap::records::Record::Message { header, data } => {
                let Some(ch) = self.channels.get(&header.channel_id) else {
                    return Err(format!("message on unknown channel {}", header.channel_id));
                };
                let (topic, stats) = (ch.topic.clone(), ch.stats);
                let s = &mut self.stats[stats];
                let t = header.log_time;
                if s.count > 0 && t > s.last_ns && t - s.last_ns > s.max_gap_ns {
                    s.max_gap_ns = t - s.last_ns;
                    s.max_gap_at_ns = s.last_ns;
                }
                if s.count == 0 {
                    s.first_ns = t;
                }
                s.last_ns = s.last_ns.max(t);
                s.count += 1;
                self.messages += 1;
                if let Err(reason) = self.assembler.message(&topic, t, &data) {
                    self.assembler.problem(&topic, header.sequence, reason);
                }
            }
            _ => {}
        }
        Ok(())
    }
}

/// Parses a recording's bytes (see the module docs).
pub fn parse_recording(bytes: &[u8]) -> Result<Recording, RecordingError> {
    if bytes.len() < mcap::MAGIC.len() || !bytes.starts_with(mcap::MAGIC) {
        return Err(RecordingError::NotMcap {
            path: std::path::PathBuf::new(),
        });
    }
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_record_length_limit(bytes.len())
        .with_emit_chunks(true);
    let mut reader = LinearReader::new_with_options(options);
    let mut fed = 0usize;
    let mut state = State::default();
    let mut integrity = None;
    // Offset of the next record: the bytes fed minus those still buffered are not exact
    // for chunks, so the offset reported is that of the last byte consumed.
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(bytes.len() - fed);
                reader.insert(n).copy_from_slice(&bytes[fed..fed + n]);
                reader.notify_read(n);
                fed += n;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                if let Err(reason) = state.record(opcode, data) {
                    integrity = Some(Integrity::Truncated {
                        offset: fed as u64,
                        reason,
                    });
                    break;
                }
            }
            Err(e) => {
                let reason = match e {
                    mcap::McapError::UnexpectedEof => "the file ends inside a record".to_string(),
                    // The length limit is the file's size: a record announcing more than
                    // is left was cut off (or its length field is damaged).
                    mcap::McapError::RecordTooLarge { opcode, len } => format!(
                        "the file ends inside a record (opcode {opcode:#04x} announces {len} bytes, {} are left)",
                        bytes.len().saturating_sub(fed)
                    ),
                    other => other.to_string(),
                };
                integrity = Some(Integrity::Truncated {
                    offset: fed as u64,
                    reason,
                });
                break;
            }
        }
    }
    let integrity = integrity.unwrap_or(if state.footer {
        Integrity::Complete
    } else {
        Integrity::NotClosed
    });
    Ok(finish(state, integrity, bytes.len() as u64))
}

fn finish(state: State, integrity: Integrity, bytes: u64) -> Recording {
    let parts = state.assembler.finish();
    Recording {
        task: parts.task,
        cell_config: state.cell_config,
        cameras: parts.cameras,
        frames: parts.frames,
        channels: state.stats,
        integrity,
        problems: parts.problems,
        problem_count: parts.problem_count,
        messages: state.messages,
        bytes,
        writer: state.writer,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attachments_with_bad_lengths_are_rejected_not_sliced() {
        assert!(attachment(&[]).is_none());
        let mut body = vec![0u8; 16];
        body.extend_from_slice(&4u32.to_le_bytes());
        body.extend_from_slice(b"cell");
        body.extend_from_slice(&0u32.to_le_bytes());
        body.extend_from_slice(&u64::MAX.to_le_bytes());
        assert!(attachment(&body).is_none());
        let mut ok = body[..body.len() - 8].to_vec();
        ok.extend_from_slice(&2u64.to_le_bytes());
        ok.extend_from_slice(b"hi");
        assert_eq!(attachment(&ok), Some(("cell".to_string(), b"hi".to_vec())));
    }

    #[test]
    fn chunks_are_framed_with_checked_lengths() {
        let mut body = vec![0u8; 28];
        body.extend_from_slice(&0u32.to_le_bytes());
        let records: Vec<u8> = [vec![op::HEADER], 2u64.to_le_bytes().to_vec(), vec![7, 8]].concat();
        body.extend_from_slice(&(records.len() as u64).to_le_bytes());
        body.extend_from_slice(&records);
        assert_eq!(
            chunk_records(&body).unwrap(),
            vec![(op::HEADER, &[7u8, 8][..])]
        );
        // an inner length past the chunk (the overflow the fuzzer found in mcap) is an error
        let mut long = body.clone();
        let at = long.len() - 10;
        long[at..at + 8].copy_from_slice(&1000u64.to_le_bytes());
        assert!(chunk_records(&long).is_err());
        let mut zstd = vec![0u8; 28];
        zstd.extend_from_slice(&4u32.to_le_bytes());
        zstd.extend_from_slice(b"zstd");
        zstd.extend_from_slice(&0u64.to_le_bytes());
        assert!(chunk_records(&zstd).unwrap_err().contains("zstd"));
        assert!(chunk_records(&[1, 2, 3]).is_err());
    }

    #[test]
    fn not_mcap() {
        assert!(matches!(
            parse_recording(b"hello"),
            Err(RecordingError::NotMcap { .. })
        ));
        assert!(matches!(
            parse_recording(b""),
            Err(RecordingError::NotMcap { .. })
        ));
    }
}
