//! Writes a rosbag2 bag as ROS 2 Jazzy does: a folder with `metadata.yaml` (version 9) and MCAP storage
//! (profile `ros2`, `ros2msg` schemas, `cdr` channels with QoS and type-hash metadata). Chunks are closed
//! every `flush_every` messages or `flush_interval`, so a writer killed with SIGKILL loses at most that;
//! the chunks' indexes wait for the summary in a temporary file, so memory does not grow with the bag.

use crate::metadata::{
    qos_text, BagInfo, FileInfo, Metadata, Nanoseconds, QosField, QosProfile, StartingTime, TopicInfo, TopicMetadata,
};
use crate::BagError;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A topic as the bag records it.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSpec {
    pub name: String,
    /// `pkg/msg/Type`
    pub type_name: String,
    /// The `ros2msg` schema text (the .msg, then its dependencies).
    pub schema_text: String,
    /// `RIHS01_…`
    pub type_hash: String,
    pub qos: Vec<QosProfile>,
}

impl TopicSpec {
    /// The spec of an AERIS (or bundled standard) message type on `name`.
    pub fn of<M: aeris_msgs::RosMessage>(name: &str, qos: QosProfile) -> Self {
        TopicSpec {
            name: name.to_string(),
            type_name: M::type_name(),
            schema_text: M::SCHEMA_TEXT.to_string(),
            type_hash: crate::rihs::hash_of::<M>(),
            qos: vec![qos],
        }
    }
}

/// The recorder node's flush policy: a recorder killed with SIGKILL loses at most the last
/// `RECORDER_FLUSH_EVERY` messages (or `RECORDER_FLUSH_INTERVAL` of them, whichever is fewer).
pub const RECORDER_FLUSH_EVERY: usize = 50;
pub const RECORDER_FLUSH_INTERVAL: Duration = Duration::from_millis(50);

#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// zstd chunk compression.
    pub compress: bool,
    /// Start a new `<name>_N.mcap` once a file holds this many bytes of messages.
    pub split_bytes: Option<u64>,
    pub flush_every: usize,
    pub flush_interval: Duration,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions { compress: false, split_bytes: None, flush_every: 1000, flush_interval: Duration::from_secs(1) }
    }
}

#[derive(Debug, Clone, Default)]
struct FileStats {
    path: String,
    start: Option<u64>,
    end: u64,
    count: u64,
}

struct Topic {
    spec: TopicSpec,
    channel: Option<u16>,
    count: u64,
}

pub struct BagWriter {
    dir: PathBuf,
    name: String,
    options: WriterOptions,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    topics: Vec<Topic>,
    files: Vec<FileStats>,
    bytes_in_file: u64,
    since_flush: usize,
    last_flush: Instant,
    sequence: u32,
}

/// Index of a topic added to a writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicId(usize);

fn mcap_err(path: &Path) -> impl Fn(mcap::McapError) -> BagError + '_ {
    move |e| BagError::Write { path: path.display().to_string(), reason: e.to_string() }
}

impl BagWriter {
    /// Creates the bag folder `dir` (which must not exist yet, or be empty).
    pub fn create(dir: &Path, options: WriterOptions) -> Result<BagWriter, BagError> {
        if dir.exists() && std::fs::read_dir(dir).map(|mut d| d.next().is_some()).unwrap_or(true) {
            return Err(BagError::Write { path: dir.display().to_string(), reason: "exists and is not empty".into() });
        }
        std::fs::create_dir_all(dir).map_err(|e| BagError::Io { path: dir.display().to_string(), cause: e })?;
        let name = dir.file_name().map_or_else(|| "bag".to_string(), |n| n.to_string_lossy().into_owned());
        let mut w = BagWriter {
            dir: dir.to_path_buf(),
            name,
            options,
            writer: None,
            topics: Vec::new(),
            files: Vec::new(),
            bytes_in_file: 0,
            since_flush: 0,
            last_flush: Instant::now(),
            sequence: 0,
        };
        w.open_file()?;
        Ok(w)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn open_file(&mut self) -> Result<(), BagError> {
        let file_name = format!("{}_{}.mcap", self.name, self.files.len());
        let path = self.dir.join(&file_name);
        let file = File::create(&path).map_err(|e| BagError::Io { path: path.display().to_string(), cause: e })?;
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("aeris-bag ", env!("CARGO_PKG_VERSION")))
            .compression(if self.options.compress { Some(mcap::Compression::Zstd) } else { None });
        let mut writer = options.create(BufWriter::new(file)).map_err(mcap_err(&path))?;
        // One index per chunk, and a chunk every `flush_every` messages: kept in memory they would grow
        // the recorder by ~14 bytes a message. An unlinked file beside the bag holds them until the
        // summary is written, and a crash leaves nothing of it behind.
        let spill = tempfile::tempfile_in(&self.dir)
            .map_err(|e| BagError::Io { path: self.dir.display().to_string(), cause: e })?;
        writer.spill_chunk_indexes(spill).map_err(mcap_err(&path))?;
        self.writer = Some(writer);
        self.files.push(FileStats { path: file_name, ..Default::default() });
        self.bytes_in_file = 0;
        for t in &mut self.topics {
            t.channel = None;
        }
        Ok(())
    }

    /// Registers a topic; messages are written with the returned id.
    pub fn add_topic(&mut self, spec: TopicSpec) -> Result<TopicId, BagError> {
        if let Some(i) = self.topics.iter().position(|t| t.spec.name == spec.name) {
            if self.topics[i].spec.type_name != spec.type_name {
                return Err(BagError::Write {
                    path: self.dir.display().to_string(),
                    reason: format!(
                        "topic {} added as {} and as {}",
                        spec.name, self.topics[i].spec.type_name, spec.type_name
                    ),
                });
            }
            return Ok(TopicId(i));
        }
        self.topics.push(Topic { spec, channel: None, count: 0 });
        Ok(TopicId(self.topics.len() - 1))
    }

    fn channel(&mut self, id: TopicId) -> Result<u16, BagError> {
        if let Some(c) = self.topics[id.0].channel {
            return Ok(c);
        }
        let path = self.current_path();
        let writer = self.writer.as_mut().expect("open while writing");
        let spec = &self.topics[id.0].spec;
        let schema =
            writer.add_schema(&spec.type_name, "ros2msg", spec.schema_text.as_bytes()).map_err(mcap_err(&path))?;
        let metadata = BTreeMap::from([
            ("offered_qos_profiles".to_string(), qos_text(&spec.qos)),
            ("topic_type_hash".to_string(), spec.type_hash.clone()),
        ]);
        let channel = writer.add_channel(schema, &spec.name, "cdr", &metadata).map_err(mcap_err(&path))?;
        self.topics[id.0].channel = Some(channel);
        Ok(channel)
    }

    fn current_path(&self) -> PathBuf {
        self.dir.join(&self.files.last().expect("a file is open").path)
    }

    /// Writes one serialized (CDR) message. `log_time` is when it was received, `publish_time` when it was
    /// sent, both in nanoseconds.
    pub fn write(&mut self, id: TopicId, log_time: u64, publish_time: u64, data: &[u8]) -> Result<(), BagError> {
        if let Some(limit) = self.options.split_bytes {
            if self.bytes_in_file >= limit {
                self.close_file()?;
                self.open_file()?;
            }
        }
        let channel_id = self.channel(id)?;
        let path = self.current_path();
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader { channel_id, sequence: self.sequence, log_time, publish_time };
        self.writer.as_mut().expect("open").write_to_known_channel(&header, data).map_err(mcap_err(&path))?;
        self.topics[id.0].count += 1;
        let file = self.files.last_mut().expect("open");
        file.start = Some(file.start.map_or(log_time, |s| s.min(log_time)));
        file.end = file.end.max(log_time);
        file.count += 1;
        self.bytes_in_file += data.len() as u64;
        self.since_flush += 1;
        if self.since_flush >= self.options.flush_every || self.last_flush.elapsed() >= self.options.flush_interval {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the open chunk and pushes it to the file, so a crash after this loses nothing before it.
    pub fn flush(&mut self) -> Result<(), BagError> {
        let path = self.current_path();
        if let Some(w) = self.writer.as_mut() {
            w.flush().map_err(mcap_err(&path))?;
        }
        self.since_flush = 0;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Flushes if the flush interval has passed (for a recorder that is idle between messages).
    pub fn tick(&mut self) -> Result<(), BagError> {
        if self.since_flush > 0 && self.last_flush.elapsed() >= self.options.flush_interval {
            self.flush()?;
        }
        Ok(())
    }

    fn info(&self) -> Metadata {
        let start = self.files.iter().filter_map(|f| f.start).min().unwrap_or(0);
        let end = self.files.iter().map(|f| f.end).max().unwrap_or(0);
        BagInfo {
            version: 9,
            storage_identifier: "mcap".into(),
            duration: Some(Nanoseconds { nanoseconds: end.saturating_sub(start) }),
            starting_time: Some(StartingTime { nanoseconds_since_epoch: start }),
            message_count: self.topics.iter().map(|t| t.count).sum(),
            topics_with_message_count: self
                .topics
                .iter()
                .map(|t| TopicInfo {
                    topic_metadata: TopicMetadata {
                        name: t.spec.name.clone(),
                        type_name: t.spec.type_name.clone(),
                        serialization_format: "cdr".into(),
                        offered_qos_profiles: QosField::List(
                            t.spec.qos.iter().map(|q| serde_yaml::to_value(q).unwrap_or_default()).collect(),
                        ),
                        type_description_hash: t.spec.type_hash.clone(),
                    },
                    message_count: t.count,
                })
                .collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: self.files.iter().map(|f| f.path.clone()).collect(),
            files: self
                .files
                .iter()
                .map(|f| FileInfo {
                    path: f.path.clone(),
                    starting_time: StartingTime { nanoseconds_since_epoch: f.start.unwrap_or(0) },
                    duration: Nanoseconds { nanoseconds: f.end.saturating_sub(f.start.unwrap_or(0)) },
                    message_count: f.count,
                })
                .collect(),
            custom_data: None,
            ros_distro: "jazzy".into(),
        }
        .into_metadata()
    }

    fn close_file(&mut self) -> Result<(), BagError> {
        let path = self.current_path();
        let text = serde_yaml::to_string(&self.info()).unwrap_or_default();
        if let Some(mut w) = self.writer.take() {
            w.write_metadata(&mcap::records::Metadata {
                name: "rosbag2".into(),
                metadata: BTreeMap::from([("serialized_metadata".to_string(), text)]),
            })
            .map_err(mcap_err(&path))?;
            w.finish().map_err(mcap_err(&path))?;
        }
        Ok(())
    }

    /// Finishes the last file and writes `metadata.yaml`; returns what it wrote.
    pub fn finish(mut self) -> Result<Metadata, BagError> {
        self.close_file()?;
        let info = self.info();
        let path = self.dir.join("metadata.yaml");
        let text = serde_yaml::to_string(&info)
            .map_err(|e| BagError::Write { path: path.display().to_string(), reason: e.to_string() })?;
        std::fs::write(&path, text).map_err(|e| BagError::Io { path: path.display().to_string(), cause: e })?;
        Ok(info)
    }
}

impl BagInfo {
    fn into_metadata(self) -> Metadata {
        Metadata { rosbag2_bagfile_information: self }
    }
}
