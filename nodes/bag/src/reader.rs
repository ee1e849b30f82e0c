//! Reads rosbag2 MCAP bags: ours and other writers' (rosbags' FILE and MESSAGE compression modes, a lone
//! `.mcap` without metadata.yaml, metadata of older versions); and bags of rosbag2's sqlite3 storage
//! (`crate::sqlite`), uncompressed or compressed per message. Safe by construction: every record length
//! is bounded by the file's own length and every decompression by a cap, so corrupt input ends in an error
//! or a salvage count, never an abort. Files are scanned linearly, which also recovers everything before a
//! cut in a file that lost its footer and summary.

use crate::metadata::Metadata;
use crate::BagError;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Decompressed data is capped at this many times the compressed size (and 4 GiB), so a forged size field
/// or a zstd bomb cannot exhaust memory.
const MAX_EXPANSION: u64 = 256;
const MAX_DECOMPRESSED: u64 = 4 << 30;

/// One message as stored: topic, type, times (ns) and the CDR payload with its encapsulation header.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMessage {
    pub topic: String,
    /// `pkg/msg/Type` (the schema name), empty for a schemaless channel.
    pub type_name: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadMode {
    /// Any damage is an error.
    Strict,
    /// Keep every message before the damage in each file, and say where reading stopped.
    Salvage,
}

impl ReadMode {
    /// The mode a command's `--salvage` flag asks for.
    pub fn salvaging(salvage: bool) -> ReadMode {
        if salvage {
            ReadMode::Salvage
        } else {
            ReadMode::Strict
        }
    }
}

/// What reading one storage file gave.
#[derive(Debug, Clone, PartialEq)]
pub struct FileReport {
    pub path: PathBuf,
    pub messages: usize,
    /// Why reading stopped early, and at which byte of the (decompressed) file.
    pub stopped: Option<(u64, String)>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadReport {
    pub files: Vec<FileReport>,
    /// The metadata.yaml could not be used (missing, or unreadable: then the storage files are scanned).
    pub metadata_problem: Option<String>,
}

impl ReadReport {
    pub fn messages(&self) -> usize {
        self.files.iter().map(|f| f.messages).sum()
    }

    pub fn is_complete(&self) -> bool {
        self.files.iter().all(|f| f.stopped.is_none())
    }

    /// One line per damaged file, for users.
    pub fn describe(&self) -> String {
        let mut s = format!("{} messages from {} file(s)", self.messages(), self.files.len());
        for f in &self.files {
            if let Some((offset, why)) = &f.stopped {
                s.push_str(&format!(
                    "; {}: recovered {} messages, stopped at byte {offset}: {why}",
                    f.path.display(),
                    f.messages
                ));
            }
        }
        if let Some(m) = &self.metadata_problem {
            s.push_str(&format!("; metadata: {m}"));
        }
        s
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Compression {
    None,
    /// The whole storage file is zstd-compressed (`.mcap.zstd`).
    File,
    /// Each message payload is zstd-compressed.
    Message,
}

/// rosbag2's storage plugins this reader knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    Mcap,
    Sqlite3,
}

impl Storage {
    /// The plugin a folder's storage files or a lone file belong to, by name: `.mcap`, `.mcap.zstd`, `.db3`.
    fn of_file(path: &Path) -> Option<Storage> {
        let name = path.to_string_lossy();
        if name.ends_with(".mcap") || name.ends_with(".mcap.zstd") {
            Some(Storage::Mcap)
        } else {
            name.ends_with(".db3").then_some(Storage::Sqlite3)
        }
    }
}

/// An opened bag: its metadata (if usable) and its storage files.
#[derive(Debug, Clone)]
pub struct Bag {
    pub path: PathBuf,
    pub metadata: Option<Metadata>,
    pub files: Vec<PathBuf>,
    pub storage: Storage,
    metadata_problem: Option<String>,
    compression: Compression,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> BagError + '_ {
    move |cause| BagError::Io { path: path.display().to_string(), cause }
}

fn starts_with(path: &Path, magic: &[u8]) -> std::io::Result<bool> {
    use std::io::Read as _;
    let mut head = Vec::with_capacity(magic.len());
    std::fs::File::open(path)?.take(magic.len() as u64).read_to_end(&mut head)?;
    Ok(head == magic)
}

impl Bag {
    /// Opens a bag folder, or a lone storage file (`.mcap`, `.mcap.zstd` or `.db3`).
    pub fn open(path: &Path) -> Result<Bag, BagError> {
        let meta = std::fs::metadata(path).map_err(io_err(path))?;
        if meta.is_file() {
            return Bag::open_file(path);
        }
        let yaml = path.join("metadata.yaml");
        let (metadata, problem) = match std::fs::read_to_string(&yaml) {
            Err(e) => (None, Some(format!("{}: {e}", yaml.display()))),
            Ok(text) => match serde_yaml::from_str::<Metadata>(&text) {
                Ok(m) => (Some(m), None),
                Err(e) => (None, Some(format!("{} is not rosbag2 metadata: {e}", yaml.display()))),
            },
        };
        let (files, storage, compression) = match &metadata {
            Some(m) => {
                let info = &m.rosbag2_bagfile_information;
                let storage = match info.storage_identifier.as_str() {
                    "mcap" => Storage::Mcap,
                    "sqlite3" => Storage::Sqlite3,
                    other => {
                        return Err(BagError::Unsupported(format!("storage `{other}` (mcap and sqlite3 are read)")))
                    }
                };
                let compression =
                    match (info.compression_format.as_str(), info.compression_mode.to_ascii_lowercase().as_str()) {
                        ("", _) | (_, "") | (_, "none") => Compression::None,
                        ("zstd", "file") if storage == Storage::Sqlite3 => {
                            return Err(BagError::Unsupported(
                                "a sqlite3 bag compressed per file (zstd/file): decompress its .db3.zstd files                                  (`zstd -d`) and open the bag again"
                                    .into(),
                            ))
                        }
                        ("zstd", "file") => Compression::File,
                        ("zstd", "message") => Compression::Message,
                        (f, m) => return Err(BagError::Unsupported(format!("compression {f}/{m}"))),
                    };
                (info.relative_file_paths.iter().map(|p| path.join(p)).collect(), storage, compression)
            }
            None => Bag::scan_folder(path)?,
        };
        if files.is_empty() {
            return Err(BagError::Unsupported(format!("{} holds no .mcap or .db3 storage file", path.display())));
        }
        Ok(Bag { path: path.to_path_buf(), metadata, files, storage, metadata_problem: problem, compression })
    }

    /// A lone storage file. One named like no storage file is judged by its first bytes: some other file
    /// (an HDF5 export, a YAML) is refused as such, not reported as a bag damaged at byte 0. A `.mcap`
    /// with a damaged start is still read and salvaged.
    fn open_file(path: &Path) -> Result<Bag, BagError> {
        let compression =
            if path.extension().is_some_and(|e| e == "zstd") { Compression::File } else { Compression::None };
        let storage = match Storage::of_file(path) {
            Some(storage) => storage,
            None if starts_with(path, mcap::MAGIC).map_err(io_err(path))? => Storage::Mcap,
            None if starts_with(path, crate::sqlite::MAGIC).map_err(io_err(path))? => Storage::Sqlite3,
            None => {
                return Err(BagError::Unsupported(format!(
                    "{} is neither a bag folder nor a storage file (it starts with neither MCAP's nor SQLite's magic \
                     bytes)",
                    path.display()
                )))
            }
        };
        Ok(Bag {
            path: path.to_path_buf(),
            metadata: None,
            files: vec![path.to_path_buf()],
            storage,
            metadata_problem: Some("a lone storage file, no metadata.yaml".into()),
            compression,
        })
    }

    /// The storage files of a folder without usable metadata: its MCAP files, else its `.db3` files.
    fn scan_folder(path: &Path) -> Result<(Vec<PathBuf>, Storage, Compression), BagError> {
        let mut found: Vec<(PathBuf, Storage)> = std::fs::read_dir(path)
            .map_err(io_err(path))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter_map(|p| Storage::of_file(&p).map(|s| (p, s)))
            .collect();
        let storage = if found.iter().any(|(_, s)| *s == Storage::Mcap) { Storage::Mcap } else { Storage::Sqlite3 };
        found.retain(|(_, s)| *s == storage);
        let mut files: Vec<PathBuf> = found.into_iter().map(|(p, _)| p).collect();
        files.sort();
        let compression = if files.iter().any(|p| p.extension().is_some_and(|e| e == "zstd")) {
            Compression::File
        } else {
            Compression::None
        };
        Ok((files, storage, compression))
    }

    /// Calls `f` with every message, file by file in file order.
    pub fn for_each(&self, mode: ReadMode, mut f: impl FnMut(RawMessage)) -> Result<ReadReport, BagError> {
        let mut report = ReadReport { files: Vec::new(), metadata_problem: self.metadata_problem.clone() };
        for file in &self.files {
            let r = self.read_file(file, mode, &mut f)?;
            report.files.push(r);
        }
        Ok(report)
    }

    /// Every message, with the report.
    pub fn read_all(&self, mode: ReadMode) -> Result<(Vec<RawMessage>, ReadReport), BagError> {
        let mut out = Vec::new();
        let report = self.for_each(mode, |m| out.push(m))?;
        Ok((out, report))
    }

    fn read_file(&self, path: &Path, mode: ReadMode, f: &mut dyn FnMut(RawMessage)) -> Result<FileReport, BagError> {
        if self.storage == Storage::Sqlite3 {
            let per_message = self.compression == Compression::Message;
            let decompress = |data: &[u8]| if per_message { decompress_message(data) } else { Ok(data.to_vec()) };
            return crate::sqlite::read_file(path, mode, &decompress, f);
        }
        let raw = match std::fs::read(path) {
            Ok(bytes) => bytes,
            Err(e) if mode == ReadMode::Salvage => {
                return Ok(FileReport { path: path.to_path_buf(), messages: 0, stopped: Some((0, e.to_string())) });
            }
            Err(e) => return Err(io_err(path)(e)),
        };
        let (bytes, decompress_problem) =
            if self.compression == Compression::File || path.extension().is_some_and(|e| e == "zstd") {
                decompress_capped(&raw)
            } else {
                (raw, None)
            };
        let corrupt = |offset: u64, messages: usize, why: String| BagError::Corrupt {
            path: path.display().to_string(),
            offset,
            messages,
            reason: why,
        };
        if let (Some(why), ReadMode::Strict) = (&decompress_problem, mode) {
            return Err(corrupt(0, 0, why.clone()));
        }
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(bytes.len().max(1024));
        let mut cursor = std::io::Cursor::new(bytes.as_slice());
        let mut reader = mcap::io::MessageReader::new_with_options(&mut cursor, options);
        let mut messages = 0;
        let mut stopped = None;
        for item in &mut reader {
            match item {
                Ok(msg) => {
                    let mut data = msg.data.into_owned();
                    if self.compression == Compression::Message {
                        match decompress_message(&data) {
                            Ok(d) => data = d,
                            Err(why) => {
                                stopped = Some(why);
                                break;
                            }
                        }
                    }
                    f(RawMessage {
                        topic: msg.channel.topic.clone(),
                        type_name: msg.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                        log_time: msg.log_time,
                        publish_time: msg.publish_time,
                        data,
                    });
                    messages += 1;
                }
                Err(e) => {
                    stopped = Some(e.to_string());
                    break;
                }
            }
        }
        drop(reader);
        let offset = cursor.position();
        // A writer killed between two chunks leaves a file that ends cleanly at a record boundary: only the
        // footer and the closing magic say that the file was finished.
        let unfinished = (stopped.is_none() && !bytes.ends_with(mcap::MAGIC))
            .then(|| "the file ends without MCAP's footer and closing magic: its writer did not finish it".to_string());
        let stopped = stopped.or(decompress_problem).or(unfinished).map(|why| (offset, why));
        match (stopped, mode) {
            (Some((offset, why)), ReadMode::Strict) => Err(corrupt(offset, messages, why)),
            (stopped, _) => Ok(FileReport { path: path.to_path_buf(), messages, stopped }),
        }
    }
}

/// zstd-decompresses what it can, up to the expansion cap; a problem is returned beside what was recovered.
fn decompress_capped(compressed: &[u8]) -> (Vec<u8>, Option<String>) {
    let cap = (compressed.len() as u64).saturating_mul(MAX_EXPANSION).clamp(1 << 20, MAX_DECOMPRESSED);
    let mut out = Vec::new();
    let decoder = match zstd::stream::read::Decoder::new(compressed) {
        Ok(d) => d,
        Err(e) => return (out, Some(format!("zstd: {e}"))),
    };
    let mut limited = decoder.take(cap + 1);
    let problem = match limited.read_to_end(&mut out) {
        Ok(_) if out.len() as u64 > cap => Some(format!("zstd: decompresses to more than {cap} bytes")),
        Ok(_) => None,
        Err(e) => Some(format!("zstd: {e}")),
    };
    out.truncate(cap as usize);
    (out, problem)
}

fn decompress_message(data: &[u8]) -> Result<Vec<u8>, String> {
    match decompress_capped(data) {
        (out, None) => Ok(out),
        (_, Some(why)) => Err(format!("message payload: {why}")),
    }
}
