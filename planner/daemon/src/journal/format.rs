//! The journal's bytes: `[length: u32 LE][crc32 of the body: u32 LE][body: postcard]` per record, and the scan
//! that reads them back, cutting a torn tail and stopping at a corrupt record with its place.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

use serde::Serialize;

use super::{Header, JournalError, MAX_RECORD, Record};

/// Reads a journal file's records without opening it for writing (for tests and reports).
pub fn read(path: &Path) -> Result<(Header, Vec<Record>), JournalError> {
    let scan = scan(path, &read_bytes(path)?)?.strict()?;
    Ok((scan.header, scan.records))
}

/// Reads only a journal's header (which cell it belongs to), without reading its records.
pub fn read_header(path: &Path) -> Result<Header, JournalError> {
    let io = |source| JournalError::Io { path: path.to_path_buf(), source };
    let not_a_journal = |why: String| JournalError::NotAJournal { path: path.to_path_buf(), why };
    let mut file = File::open(path).map_err(io)?;
    let mut head = [0u8; 8];
    file.read_exact(&mut head).map_err(|_| not_a_journal("the header is incomplete".into()))?;
    let length = u32::from_le_bytes([head[0], head[1], head[2], head[3]]);
    if length > MAX_RECORD {
        return Err(not_a_journal(format!("header length {length}")));
    }
    let mut frame = head.to_vec();
    frame.resize(8 + length as usize, 0);
    file.read_exact(&mut frame[8..]).map_err(|_| not_a_journal("the header is incomplete".into()))?;
    match next_frame(&frame, 0) {
        Frame::Complete { body, .. } => postcard::from_bytes(body).map_err(|e| not_a_journal(e.to_string())),
        Frame::Torn => Err(not_a_journal("the header is incomplete".into())),
        Frame::Bad(why) => Err(not_a_journal(why)),
    }
}

pub(super) fn read_bytes(path: &Path) -> Result<Vec<u8>, JournalError> {
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|source| JournalError::Io { path: path.to_path_buf(), source })?;
    Ok(bytes)
}

/// What a pass over a journal's bytes found: the records up to the end, a torn tail, or a corrupt record.
pub(super) struct Scan {
    pub(super) header: Header,
    /// Every intact record before the end (or before the corrupt one).
    pub(super) records: Vec<Record>,
    pub(super) torn_at: Option<u64>,
    /// A damaged record with intact records after it: where the scan stopped.
    pub(super) corrupt: Option<JournalError>,
}

impl Scan {
    /// The scan, unless it stopped at a corrupt record: the planner never acts on a journal it cannot read whole.
    pub(super) fn strict(self) -> Result<Scan, JournalError> {
        match self.corrupt {
            Some(e) => Err(e),
            None => Ok(self),
        }
    }
}

/// Reads every record after the header. Only an unreadable header is an error here; a corrupt record ends the
/// scan with what came before it (see [`Scan::strict`]).
pub(super) fn scan(path: &Path, bytes: &[u8]) -> Result<Scan, JournalError> {
    let not_a_journal = |why: String| JournalError::NotAJournal { path: path.to_path_buf(), why };
    let (header, mut offset) = match next_frame(bytes, 0) {
        Frame::Complete { body, next } => {
            let header: Header = postcard::from_bytes(body).map_err(|e| not_a_journal(e.to_string()))?;
            (header, next)
        }
        Frame::Torn => return Err(not_a_journal("the header is incomplete".into())),
        Frame::Bad(why) => return Err(not_a_journal(why)),
    };
    let mut records = Vec::new();
    let corrupt = |records, index, offset: usize, why| Scan {
        header: header.clone(),
        records,
        torn_at: None,
        corrupt: Some(JournalError::Corrupt { path: path.to_path_buf(), index, offset: offset as u64, why }),
    };
    while offset < bytes.len() {
        let index = records.len() as u64 + 1;
        let frame = next_frame(bytes, offset);
        // A frame that runs past the end, or a bad frame that ends the file, is a torn write (a crash can leave zeros
        // there), unless an intact record follows: then the damage is in the middle (a flipped length byte makes a
        // frame look torn), and cutting the file there would lose every record after it.
        let torn = match &frame {
            Frame::Torn => true,
            Frame::Bad(_) => is_last_frame(bytes, offset),
            Frame::Complete { .. } => false,
        };
        if torn {
            if let Some(at) = intact_record_after(bytes, offset) {
                let why = format!("its frame is damaged, yet an intact record follows at byte {at}");
                return Ok(corrupt(records, index, offset, why));
            }
            return Ok(Scan { header, records, torn_at: Some(offset as u64), corrupt: None });
        }
        match frame {
            Frame::Complete { body, next } => match postcard::from_bytes::<Record>(body) {
                Ok(record) => {
                    records.push(record);
                    offset = next;
                }
                Err(e) => return Ok(corrupt(records, index, offset, format!("undecodable body: {e}"))),
            },
            Frame::Torn => return Ok(Scan { header, records, torn_at: Some(offset as u64), corrupt: None }),
            Frame::Bad(why) => return Ok(corrupt(records, index, offset, why)),
        }
    }
    Ok(Scan { header, records, torn_at: None, corrupt: None })
}

pub(super) enum Frame<'a> {
    Complete {
        body: &'a [u8],
        next: usize,
    },
    /// The bytes end inside the frame.
    Torn,
    Bad(String),
}

pub(super) fn next_frame(bytes: &[u8], offset: usize) -> Frame<'_> {
    let Some(head) = bytes.get(offset..offset + 8) else { return Frame::Torn };
    let length = u32::from_le_bytes([head[0], head[1], head[2], head[3]]);
    let crc = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
    if length > MAX_RECORD {
        return Frame::Bad(format!("length {length} exceeds the largest record ({MAX_RECORD})"));
    }
    let start = offset + 8;
    let end = start + length as usize;
    let Some(body) = bytes.get(start..end) else { return Frame::Torn };
    if crc32fast::hash(body) != crc {
        return Frame::Bad("checksum mismatch".into());
    }
    Frame::Complete { body, next: end }
}

/// The offset of the first intact record (its checksum matches and it decodes) after `offset`, if any.
pub(super) fn intact_record_after(bytes: &[u8], offset: usize) -> Option<usize> {
    (offset + 1..bytes.len().saturating_sub(8)).find(|&p| match next_frame(bytes, p) {
        Frame::Complete { body, .. } => !body.is_empty() && postcard::from_bytes::<Record>(body).is_ok(),
        _ => false,
    })
}

/// Whether the bad frame at `offset` is the file's last: nothing decodable follows where its length says it ends.
pub(super) fn is_last_frame(bytes: &[u8], offset: usize) -> bool {
    let Some(head) = bytes.get(offset..offset + 8) else { return true };
    let length = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
    offset.saturating_add(8).saturating_add(length) >= bytes.len()
}

pub(super) fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    // Serialising our own plain types into a Vec cannot fail.
    postcard::to_allocvec(value).unwrap_or_default()
}

pub(super) fn frame(out: &mut Vec<u8>, body: &[u8]) {
    let length = u32::try_from(body.len()).unwrap_or(u32::MAX);
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(body).to_le_bytes());
    out.extend_from_slice(body);
}

/// Makes a rename or a creation in `path`'s folder durable.
pub(crate) fn sync_dir(path: &Path) -> io::Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => File::open(dir)?.sync_all(),
        _ => Ok(()),
    }
}
