//! Writes recordings: MCAP files with the state and statistics channels, rotated by size or time.
//!
//! Each file is complete on its own: header, both schemas and channels, and an `rtd.info` metadata
//! record (the daemon's joint names, period, schema version) come first, so any one file of a
//! rotated recording opens in Foxglove and in `rtd-log info|export|plot`. Messages go into LZ4
//! chunks; [`RecordingWriter::flush`] closes the open chunk and hands it to the kernel, so a killed
//! recorder (SIGKILL, power is another matter: nothing here calls fsync) loses at most what arrived
//! since the last flush. [`RecordingWriter::finish`] writes an `rtd.recording` metadata record (the
//! counts) and MCAP's summary section; a file without them was not closed cleanly but still reads.
//!
//! Names: without rotation the file is exactly the path given; with rotation the files are
//! `<stem>-000.mcap`, `<stem>-001.mcap`, … next to it.
//!
//! What it deliberately does not do: talk to the daemon or decide when to flush (the recorder
//! does, by wall-clock time).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, McapError, WriteOptions, Writer};
use rtd_ipc_types::{DaemonInfo, DaemonStats, StateSample};

use crate::gap::SequenceTracker;
use crate::schema;

/// Metadata record with the daemon's info, written first in every file.
pub const INFO_METADATA: &str = "rtd.info";
/// Metadata record with the file's counts, written when a file is closed cleanly.
pub const RECORDING_METADATA: &str = "rtd.recording";
/// MCAP profile string of rtd recordings.
pub const PROFILE: &str = "rtd";

/// When to start a new file. `None` fields never trigger.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rotation {
    /// Start a new file once the current one holds at least this many bytes (checked at each flush).
    pub max_bytes: Option<u64>,
    /// Start a new file once the current one spans this much sample time, ns.
    pub max_span_ns: Option<u64>,
}

impl Rotation {
    /// True if either limit is set.
    pub const fn enabled(&self) -> bool {
        self.max_bytes.is_some() || self.max_span_ns.is_some()
    }
}

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
    /// A file could not be created or written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The MCAP writer failed (an I/O error underneath, usually).
    #[error("cannot write {path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The MCAP error.
        source: McapError,
    },
}

/// What one closed file holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileSummary {
    /// Its path.
    pub path: PathBuf,
    /// Its size, bytes.
    pub bytes: u64,
    /// State samples in it and their sequence accounting.
    pub states: SequenceTracker,
    /// Statistics snapshots in it.
    pub stats: u64,
}

/// The daemon's info as MCAP metadata: `instance`, `schema_version`, `period_ns`, `pid`,
/// `start_t_ns`, `joint_count`, `joint.<i>.name`, `joint.<i>.gear_ratio`, … (joint side units),
/// `bus.<i>.name`.
pub fn info_metadata(info: &DaemonInfo, instance: &str) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("instance".into(), instance.to_owned());
    m.insert(
        "recorder".into(),
        format!("rtd-log {}", env!("CARGO_PKG_VERSION")),
    );
    m.insert("schema_version".into(), info.schema_version.to_string());
    m.insert("period_ns".into(), info.period_ns.to_string());
    m.insert("pid".into(), info.pid.to_string());
    m.insert("start_t_ns".into(), info.start_t_ns.to_string());
    m.insert("joint_count".into(), info.joints().len().to_string());
    for (i, j) in info.joints().iter().enumerate() {
        let key = |k: &str| format!("joint.{i}.{k}");
        m.insert(key("name"), j.name.as_str().unwrap_or("?").to_owned());
        m.insert(key("bus"), j.bus.to_string());
        m.insert(key("gear_ratio"), j.gear_ratio.to_string());
        m.insert(key("position_min_rad"), j.position_min_rad.to_string());
        m.insert(key("position_max_rad"), j.position_max_rad.to_string());
        m.insert(key("velocity_max_rad_s"), j.velocity_max_rad_s.to_string());
        m.insert(
            key("acceleration_max_rad_s2"),
            j.acceleration_max_rad_s2.to_string(),
        );
        m.insert(key("current_max_a"), j.current_max_a.to_string());
    }
    for (i, b) in info.bus_names().iter().enumerate() {
        m.insert(format!("bus.{i}.name"), b.as_str().unwrap_or("?").to_owned());
    }
    m
}

/// The joint names of `info`, in index order (`?` for a name that is not UTF-8).
pub fn joint_names(info: &DaemonInfo) -> Vec<String> {
    info.joints()
        .iter()
        .map(|j| j.name.as_str().unwrap_or("?").to_owned())
        .collect()
}

struct OpenFile {
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    /// The same open file, for its size.
    handle: File,
    state_channel: u16,
    stats_channel: u16,
    first_t_ns: Option<u64>,
    states: SequenceTracker,
    stats: u64,
    state_sequence: u32,
    stats_sequence: u32,
}

impl OpenFile {
    fn create(path: &Path, metadata: &BTreeMap<String, String>) -> Result<Self, WriteError> {
        let io = |source| WriteError::Io {
            path: path.to_owned(),
            source,
        };
        let mc = |source| WriteError::Mcap {
            path: path.to_owned(),
            source,
        };
        // Never overwrite: a restarted recorder must not truncate an earlier recording.
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(io)?;
        let handle = file.try_clone().map_err(io)?;
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Lz4))
            .profile(PROFILE)
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(mc)?;
        let state_schema = writer
            .add_schema(
                schema::STATE_SCHEMA_NAME,
                schema::SCHEMA_ENCODING,
                schema::STATE_SCHEMA.as_bytes(),
            )
            .map_err(mc)?;
        let stats_schema = writer
            .add_schema(
                schema::STATS_SCHEMA_NAME,
                schema::SCHEMA_ENCODING,
                schema::stats_schema().as_bytes(),
            )
            .map_err(mc)?;
        let state_channel = writer
            .add_channel(
                state_schema,
                schema::STATE_TOPIC,
                schema::MESSAGE_ENCODING,
                &BTreeMap::new(),
            )
            .map_err(mc)?;
        let stats_channel = writer
            .add_channel(
                stats_schema,
                schema::STATS_TOPIC,
                schema::MESSAGE_ENCODING,
                &BTreeMap::new(),
            )
            .map_err(mc)?;
        writer
            .write_metadata(&Metadata {
                name: INFO_METADATA.into(),
                metadata: metadata.clone(),
            })
            .map_err(mc)?;
        writer.flush().map_err(mc)?;
        Ok(Self {
            path: path.to_owned(),
            writer,
            handle,
            state_channel,
            stats_channel,
            first_t_ns: None,
            states: SequenceTracker::new(),
            stats: 0,
            state_sequence: 0,
            stats_sequence: 0,
        })
    }

    fn mcap_error(&self, source: McapError) -> WriteError {
        WriteError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn bytes(&self) -> Result<u64, WriteError> {
        self.handle
            .metadata()
            .map(|m| m.len())
            .map_err(|source| WriteError::Io {
                path: self.path.clone(),
                source,
            })
    }

    fn finish(mut self) -> Result<FileSummary, WriteError> {
        let mut counts = BTreeMap::new();
        counts.insert("state_samples".into(), self.states.samples.to_string());
        counts.insert("stats_samples".into(), self.stats.to_string());
        counts.insert("missing_samples".into(), self.states.missing.to_string());
        counts.insert("gaps".into(), self.states.gaps.to_string());
        counts.insert("restarts".into(), self.states.restarts.to_string());
        if let (Some(first), Some(last)) = (self.states.first, self.states.last()) {
            counts.insert("first_seq".into(), first.to_string());
            counts.insert("last_seq".into(), last.to_string());
        }
        let meta = Metadata {
            name: RECORDING_METADATA.into(),
            metadata: counts,
        };
        self.writer
            .write_metadata(&meta)
            .and_then(|()| self.writer.finish().map(drop))
            .map_err(|e| self.mcap_error(e))?;
        // `finish` flushed the buffer; dropping the writer closes the file.
        drop(self.writer);
        let bytes = self.handle.metadata().map(|m| m.len()).unwrap_or(0);
        Ok(FileSummary {
            path: self.path,
            bytes,
            states: self.states,
            stats: self.stats,
        })
    }
}

/// A recording in progress: the current file and the closed ones.
pub struct RecordingWriter {
    base: PathBuf,
    rotation: Rotation,
    metadata: BTreeMap<String, String>,
    names: Vec<String>,
    current: Option<OpenFile>,
    next_index: u32,
    closed: Vec<FileSummary>,
    buf: Vec<u8>,
}

impl core::fmt::Debug for RecordingWriter {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("base", &self.base)
            .field("rotation", &self.rotation)
            .field("closed", &self.closed.len())
            .finish_non_exhaustive()
    }
}

/// The `index`-th file of a rotated recording at `base`: `<stem>-<index:03>.<ext>`.
pub fn rotated_path(base: &Path, index: u32) -> PathBuf {
    let stem = base
        .file_stem()
        .map_or_else(|| "rtd".into(), |s| s.to_string_lossy());
    let ext = base
        .extension()
        .map_or_else(|| "mcap".into(), |s| s.to_string_lossy());
    base.with_file_name(format!("{stem}-{index:03}.{ext}"))
}

impl RecordingWriter {
    /// Start a recording at `base` (the first file is created at once, so a bad path fails here).
    /// `metadata` goes into every file as [`INFO_METADATA`]; `names` are the joint names written
    /// into every state message.
    ///
    /// # Errors
    /// [`WriteError`] if the first file cannot be created.
    pub fn create(
        base: &Path,
        rotation: Rotation,
        metadata: BTreeMap<String, String>,
        names: Vec<String>,
    ) -> Result<Self, WriteError> {
        let mut w = Self {
            base: base.to_owned(),
            rotation,
            metadata,
            names,
            current: None,
            next_index: 0,
            closed: Vec::new(),
            buf: Vec::with_capacity(8 << 10),
        };
        w.open_next()?;
        Ok(w)
    }

    fn open_next(&mut self) -> Result<&mut OpenFile, WriteError> {
        let path = if self.rotation.enabled() {
            rotated_path(&self.base, self.next_index)
        } else {
            self.base.clone()
        };
        self.next_index += 1;
        Ok(self.current.insert(OpenFile::create(&path, &self.metadata)?))
    }

    fn current(&mut self) -> Result<&mut OpenFile, WriteError> {
        if self.current.is_none() {
            self.open_next()?;
        }
        // Present: opened just above if it was not.
        self.current.as_mut().ok_or_else(|| unreachable_io(&self.base))
    }

    fn rotate(&mut self) -> Result<(), WriteError> {
        if let Some(file) = self.current.take() {
            self.closed.push(file.finish()?);
        }
        Ok(())
    }

    /// Append one state sample (log time = the sample's `t_ns`). Starts a new file first when the
    /// time limit is reached.
    ///
    /// # Errors
    /// [`WriteError`].
    pub fn write_state(&mut self, sample: &StateSample) -> Result<(), WriteError> {
        if let (Some(span), Some(file)) = (self.rotation.max_span_ns, self.current.as_ref())
            && file
                .first_t_ns
                .is_some_and(|t0| sample.t_ns.saturating_sub(t0) >= span)
        {
            self.rotate()?;
        }
        let mut buf = core::mem::take(&mut self.buf);
        schema::encode_state(sample, &self.names, &mut buf);
        let file = self.current()?;
        file.first_t_ns.get_or_insert(sample.t_ns);
        file.states.observe(sample.seq);
        let header = MessageHeader {
            channel_id: file.state_channel,
            sequence: file.state_sequence,
            log_time: sample.t_ns,
            publish_time: sample.t_ns,
        };
        file.state_sequence = file.state_sequence.wrapping_add(1);
        let r = file
            .writer
            .write_to_known_channel(&header, &buf)
            .map_err(|e| file.mcap_error(e));
        self.buf = buf;
        r
    }

    /// Append one statistics snapshot (log time = its `t_ns`).
    ///
    /// # Errors
    /// [`WriteError`].
    pub fn write_stats(&mut self, stats: &DaemonStats) -> Result<(), WriteError> {
        let mut buf = core::mem::take(&mut self.buf);
        schema::encode_stats(stats, &mut buf);
        let file = self.current()?;
        file.stats += 1;
        let header = MessageHeader {
            channel_id: file.stats_channel,
            sequence: file.stats_sequence,
            log_time: stats.t_ns,
            publish_time: stats.t_ns,
        };
        file.stats_sequence = file.stats_sequence.wrapping_add(1);
        let r = file
            .writer
            .write_to_known_channel(&header, &buf)
            .map_err(|e| file.mcap_error(e));
        self.buf = buf;
        r
    }

    /// Close the open chunk and write it to the file (the kernel's page cache), then start a new
    /// file if the size limit is reached.
    ///
    /// # Errors
    /// [`WriteError`].
    pub fn flush(&mut self) -> Result<(), WriteError> {
        let Some(file) = self.current.as_mut() else {
            return Ok(());
        };
        file.writer.flush().map_err(|e| file.mcap_error(e))?;
        if let Some(max) = self.rotation.max_bytes
            && file.bytes()? >= max
        {
            self.rotate()?;
        }
        Ok(())
    }

    /// Files closed so far.
    pub fn closed(&self) -> &[FileSummary] {
        &self.closed
    }

    /// Close the current file cleanly and return every file of the recording, in order.
    ///
    /// # Errors
    /// [`WriteError`].
    pub fn finish(mut self) -> Result<Vec<FileSummary>, WriteError> {
        self.rotate()?;
        Ok(core::mem::take(&mut self.closed))
    }
}

fn unreachable_io(path: &Path) -> WriteError {
    WriteError::Io {
        path: path.to_owned(),
        source: std::io::Error::other("no open file"),
    }
}
