//! The world's ledger (`ledger_out`): one JSON line for every action message the world takes off the wire
//! and for every state it publishes, each written with a single write(2) as it happens, so the ledger of
//! a SIGKILLed world still holds everything it judged (the kernel keeps what was written; only the machine
//! going down loses the tail). With the publisher and sequence number of each sample, an operator can
//! account for every message: which process sent it, which world judged it, and what became of it.

use serde::{Deserialize, Serialize};
use std::io::Write as _;

/// One line of the ledger.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LedgerEntry {
    /// The first line of a world start: its attempt id and the GUID (hex) of its `/world/state` writer.
    Start { attempt: u64, state_writer: String },
    /// A message taken from `/uav{uav}/action` in slot (`episode`, `slot`): its publisher's GUID (hex), its
    /// sequence number on that publisher, and what became of it ([`verdict`](crate::slot::Verdict::name),
    /// or `undecodable`).
    Action { uav: usize, publisher: String, sequence: i64, episode: u64, slot: u64, verdict: String },
    /// A state this world published, the `sequence`-th sample of its state writer.
    State { episode: u64, slot: u64, sequence: u64 },
}

/// Where the entries go: nowhere without `ledger_out`.
pub struct Ledger {
    file: Option<std::fs::File>,
}

impl Ledger {
    /// Appends to `path` (a resumed world continues the same ledger), or writes nothing.
    pub fn open(path: Option<&str>) -> std::io::Result<Ledger> {
        let file = match path {
            Some(p) => Some(std::fs::OpenOptions::new().create(true).append(true).open(p)?),
            None => None,
        };
        Ok(Ledger { file })
    }

    /// Writes `entry` as one line in one write: unbuffered, so nothing waits in this process to be lost.
    pub fn write(&mut self, entry: &LedgerEntry) -> std::io::Result<()> {
        let Some(file) = self.file.as_mut() else { return Ok(()) };
        let mut line = serde_json::to_string(entry).map_err(std::io::Error::other)?;
        line.push('\n');
        file.write_all(line.as_bytes())
    }
}

/// Reads a ledger: its entries in order; a last line cut by a kill mid-write is left out, any other line
/// that is not an entry is an error naming it.
pub fn read(path: &std::path::Path) -> anyhow::Result<Vec<LedgerEntry>> {
    use anyhow::Context as _;
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let complete = text.rfind('\n').map_or("", |end| &text[..end]);
    complete
        .lines()
        .enumerate()
        .map(|(i, line)| {
            serde_json::from_str(line).with_context(|| format!("{} line {}: not a ledger entry", path.display(), i + 1))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_read_back_as_written_and_a_torn_last_line_is_left_out() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ledger.jsonl");
        let entries = [
            LedgerEntry::Start { attempt: 7, state_writer: "01ab".into() },
            LedgerEntry::Action {
                uav: 2,
                publisher: "ff00".into(),
                sequence: 41,
                episode: 3,
                slot: 5,
                verdict: "impostor".into(),
            },
            LedgerEntry::State { episode: 3, slot: 5, sequence: 606 },
        ];
        let mut ledger = Ledger::open(Some(path.to_str().unwrap())).unwrap();
        for e in &entries {
            ledger.write(e).unwrap();
        }
        drop(ledger);
        assert_eq!(read(&path).unwrap(), entries);
        // A kill in the middle of a write leaves part of a line: the complete ones still count.
        std::fs::OpenOptions::new().append(true).open(&path).unwrap().write_all(b"{\"state\":{\"epis").unwrap();
        assert_eq!(read(&path).unwrap(), entries);
        std::fs::write(&path, "{\"state\":1}\n").unwrap();
        let err = format!("{:#}", read(&path).unwrap_err());
        assert!(err.contains("line 1: not a ledger entry"), "{err}");
    }
}
