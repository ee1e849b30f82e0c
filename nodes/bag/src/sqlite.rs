//! rosbag2's sqlite3 storage (`.db3`, the default until Iron and still an option in Jazzy), read-only: the
//! `messages` table joined with `topics`, in timestamp order as `ros2 bag play` reads it. The storage keeps
//! one time per message (the receive time), so it is both the log and the publish time here.
//!
//! SQLite checks its own pages: a damaged file ends in an SQLite error, reported as the bag's damage after
//! the messages read so far (kept by `ReadMode::Salvage`), never an abort.

use crate::reader::{FileReport, RawMessage, ReadMode};
use crate::BagError;
use rusqlite::{Connection, OpenFlags};
use std::path::Path;

/// The first 16 bytes of every SQLite 3 database file.
pub const MAGIC: &[u8; 16] = b"SQLite format 3\0";

/// Undoes a stored payload's compression (zstd per message), or returns it as it is.
pub type Decompress<'a> = &'a dyn Fn(&[u8]) -> Result<Vec<u8>, String>;

const MESSAGES: &str = "SELECT topics.name, topics.type, messages.timestamp, messages.data \
     FROM messages JOIN topics ON messages.topic_id = topics.id ORDER BY messages.timestamp, messages.id";

/// Calls `f` with every message of the storage file `path`; `decompress` undoes per-message compression.
pub fn read_file(
    path: &Path,
    mode: ReadMode,
    decompress: Decompress<'_>,
    f: &mut dyn FnMut(RawMessage),
) -> Result<FileReport, BagError> {
    let mut messages = 0;
    let stopped = read_rows(path, decompress, &mut |m| {
        f(m);
        messages += 1;
    })
    .err();
    match (stopped, mode) {
        (Some(reason), ReadMode::Strict) => {
            Err(BagError::Corrupt { path: path.display().to_string(), offset: 0, messages, reason })
        }
        // SQLite reads by page, not by offset: a salvage stops at a message, byte 0 says no more.
        (stopped, _) => Ok(FileReport { path: path.to_path_buf(), messages, stopped: stopped.map(|why| (0, why)) }),
    }
}

fn read_rows(path: &Path, decompress: Decompress<'_>, f: &mut dyn FnMut(RawMessage)) -> Result<(), String> {
    let sqlite = |e: rusqlite::Error| format!("sqlite3: {e}");
    // Read-only and without a journal of its own, so a bag on a read-only medium opens too.
    let flags = OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let db = Connection::open_with_flags(path, flags).map_err(sqlite)?;
    let mut query = db.prepare(MESSAGES).map_err(|e| format!("not a rosbag2 sqlite3 storage file: {e}"))?;
    let mut rows = query.query([]).map_err(sqlite)?;
    while let Some(row) = rows.next().map_err(sqlite)? {
        let timestamp: i64 = row.get(2).map_err(sqlite)?;
        let stored: Vec<u8> = row.get(3).map_err(sqlite)?;
        let log_time = u64::try_from(timestamp).map_err(|_| format!("a message with a negative time {timestamp}"))?;
        f(RawMessage {
            topic: row.get(0).map_err(sqlite)?,
            type_name: row.get(1).map_err(sqlite)?,
            log_time,
            publish_time: log_time,
            data: decompress(&stored)?,
        });
    }
    Ok(())
}
