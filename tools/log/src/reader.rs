//! Reads recordings back: one pass over an MCAP file for what `rtd-log info` reports, and a
//! streaming walk over the state messages for export and plots.
//!
//! The reader scans the file from the start and does not need MCAP's summary section, so a file
//! whose recorder was killed reads up to its last complete chunk; the part after it is reported
//! ([`FileInfo::clean`], [`FileInfo::tail_error`]), not fatal. A damaged chunk ends the walk before
//! any of its samples ([`crate::checked`]): what is read was recorded. Files that are not MCAP, or MCAP
//! without rtd's state channel, are refused with a message saying so.
//!
//! What it deliberately does not do: seek by time or use the indexes (every use here reads the whole
//! file), or hold all samples in memory.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::Record;

use crate::checked::{Damage, Records};
use crate::gap::SequenceTracker;
use rtd_ipc_types::DaemonStats;

use crate::schema::{self, DecodeError, StateRecord, StatsLayout};
use crate::writer::{INFO_METADATA, RECORDING_METADATA};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file does not start with MCAP's magic bytes.
    #[error("{path} is not an MCAP file")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// MCAP, but not an rtd-log recording (no state channel with rtd's schema and encoding).
    #[error(
        "{path} is an MCAP file but not an rtd-log recording (no {topic} channel with schema {schema} in {encoding})"
    )]
    Foreign {
        /// The file.
        path: PathBuf,
        /// The topic looked for.
        topic: &'static str,
        /// The schema name looked for.
        schema: &'static str,
        /// The message encoding looked for.
        encoding: &'static str,
    },
    /// The file is damaged before its first state message could be read.
    #[error("{path} is damaged: {source}")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// What the checked walk found.
        source: Damage,
    },
    /// A state or statistics message does not decode.
    #[error("{path}: message {index} on {topic} does not decode: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: &'static str,
        /// Index of the message on that topic, from 0.
        index: u64,
        /// Why.
        source: DecodeError,
    },
}

/// What a recording holds (from one pass over the file).
#[derive(Clone, Debug, PartialEq)]
pub struct FileInfo {
    /// The file.
    pub path: PathBuf,
    /// Its size, bytes.
    pub bytes: u64,
    /// True if the file ends with MCAP's footer and the recorder's closing metadata.
    pub clean: bool,
    /// What stopped the scan before the end, for a file that was not closed (e.g. a truncated chunk).
    pub tail_error: Option<String>,
    /// The `rtd.info` metadata (daemon and joints), empty if absent.
    pub info: BTreeMap<String, String>,
    /// The `rtd.recording` metadata written at a clean close, empty if absent.
    pub recording: BTreeMap<String, String>,
    /// Joint names: from the first state message, else from `rtd.info`.
    pub joints: Vec<String>,
    /// State messages and their sequence accounting.
    pub states: SequenceTracker,
    /// Time of the first and the last state message, ns (daemon's CLOCK_MONOTONIC).
    pub time_range_ns: Option<(u64, u64)>,
    /// Statistics messages.
    pub stats: u64,
    /// The last statistics snapshot.
    pub last_stats: Option<DaemonStats>,
}

impl FileInfo {
    /// Recorded time span, s (0 for fewer than two samples).
    pub fn duration_s(&self) -> f64 {
        self.time_range_ns
            .map_or(0.0, |(a, b)| b.saturating_sub(a) as f64 * 1e-9)
    }

    /// The control period from the metadata, ns.
    pub fn period_ns(&self) -> Option<u64> {
        self.info.get("period_ns").and_then(|v| v.parse().ok())
    }
}

/// An opened recording (the whole file in memory).
#[derive(Debug)]
pub struct Recording {
    path: PathBuf,
    bytes: Vec<u8>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Topic {
    State,
    Stats,
    Other,
}

impl Recording {
    /// Read `path` and check that it is MCAP.
    ///
    /// # Errors
    /// [`ReadError::Io`], [`ReadError::NotMcap`].
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_bytes(path, bytes)
    }

    /// A recording already in memory; `path` names it in errors.
    ///
    /// # Errors
    /// [`ReadError::NotMcap`].
    pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<Self, ReadError> {
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(ReadError::NotMcap {
                path: path.to_owned(),
            });
        }
        Ok(Self {
            path: path.to_owned(),
            bytes,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Walk every record: `on_meta` gets each metadata record, `on_msg` each message (topic kind, log
    /// time, data). Returns whether the footer was reached, the damage that stopped the walk early (a
    /// damaged or truncated tail; a damaged chunk yields none of its records: [`crate::checked`]),
    /// and whether rtd's state channel was seen.
    fn walk(
        &self,
        mut on_meta: impl FnMut(&str, &BTreeMap<String, String>),
        mut on_msg: impl FnMut(Topic, u64, &[u8], Option<&StatsLayout>) -> Result<(), ReadError>,
    ) -> Result<(bool, Option<Damage>, bool), ReadError> {
        let records = Records::new(&self.bytes);
        let mut schemas: BTreeMap<u16, (String, Vec<u8>)> = BTreeMap::new();
        let mut channels: BTreeMap<u16, Topic> = BTreeMap::new();
        // The statistics channels' layouts, read from the schema text each file carries.
        let mut layouts: BTreeMap<u16, StatsLayout> = BTreeMap::new();
        let mut has_state_channel = false;
        let mut footer = false;
        for record in records {
            let record = match record {
                Ok(r) => r,
                Err(e) => return Ok((false, Some(e), has_state_channel)),
            };
            match record {
                Record::Schema { header, data } if header.encoding == schema::SCHEMA_ENCODING => {
                    schemas.insert(header.id, (header.name, data.into_owned()));
                }
                Record::Channel(c) => {
                    let schema_name = schemas.get(&c.schema_id).map(|s| s.0.as_str());
                    let cdr = c.message_encoding == schema::MESSAGE_ENCODING;
                    let topic = match (c.topic.as_str(), schema_name) {
                        (schema::STATE_TOPIC, Some(schema::STATE_SCHEMA_NAME)) if cdr => Topic::State,
                        (schema::STATS_TOPIC, Some(schema::STATS_SCHEMA_NAME)) if cdr => Topic::Stats,
                        _ => Topic::Other,
                    };
                    has_state_channel |= topic == Topic::State;
                    if topic == Topic::Stats {
                        let text = schemas.get(&c.schema_id).map_or(&[][..], |s| s.1.as_slice());
                        let layout = StatsLayout::parse(&String::from_utf8_lossy(text))
                            .map_err(|e| self.decode_error(schema::STATS_TOPIC, 0, e))?;
                        layouts.insert(c.id, layout);
                    }
                    channels.insert(c.id, topic);
                }
                Record::Metadata(m) => on_meta(&m.name, &m.metadata),
                Record::Message { header, data } => {
                    let topic = channels.get(&header.channel_id).copied().unwrap_or(Topic::Other);
                    on_msg(topic, header.log_time, &data, layouts.get(&header.channel_id))?;
                }
                Record::Footer(_) => footer = true,
                _ => {}
            }
        }
        // Closed means written to the end: the footer and the closing magic after it (the reader skips the end
        // magic, so a file cut inside it would otherwise read as closed; found by the mcap_reader fuzz target).
        Ok((
            footer && self.bytes.ends_with(mcap::MAGIC),
            None,
            has_state_channel,
        ))
    }

    fn foreign(&self) -> ReadError {
        ReadError::Foreign {
            path: self.path.clone(),
            topic: schema::STATE_TOPIC,
            schema: schema::STATE_SCHEMA_NAME,
            encoding: schema::MESSAGE_ENCODING,
        }
    }

    fn decode_error(&self, topic: &'static str, index: u64, source: DecodeError) -> ReadError {
        ReadError::Decode {
            path: self.path.clone(),
            topic,
            index,
            source,
        }
    }

    /// One pass: counts, gaps, time range, metadata.
    ///
    /// # Errors
    /// [`ReadError::Foreign`] without rtd's state channel, [`ReadError::Damaged`] if the file
    /// breaks before any record, [`ReadError::Decode`] for a message that does not decode.
    pub fn info(&self) -> Result<FileInfo, ReadError> {
        let mut info = BTreeMap::new();
        let mut recording = BTreeMap::new();
        let mut states = SequenceTracker::new();
        let mut range: Option<(u64, u64)> = None;
        let mut joints: Option<Vec<String>> = None;
        let (mut stats, mut last_stats) = (0u64, None);
        let (clean, tail, has_state) = self.walk(
            |name, m| match name {
                INFO_METADATA => info = m.clone(),
                RECORDING_METADATA => recording = m.clone(),
                _ => {}
            },
            |topic, _log_time, data, layout| {
                match topic {
                    Topic::State => {
                        let s = schema::decode_state(data)
                            .map_err(|e| self.decode_error(schema::STATE_TOPIC, states.samples, e))?;
                        states.observe(s.seq);
                        range = Some(range.map_or((s.t_ns, s.t_ns), |(a, b)| (a.min(s.t_ns), b.max(s.t_ns))));
                        joints.get_or_insert_with(|| s.joints.iter().map(|j| j.name.clone()).collect());
                    }
                    Topic::Stats => {
                        let s = layout
                            .map_or_else(|| schema::decode_stats(data), |l| l.decode(data))
                            .map_err(|e| self.decode_error(schema::STATS_TOPIC, stats, e))?;
                        stats += 1;
                        last_stats = Some(s);
                    }
                    Topic::Other => {}
                }
                Ok(())
            },
        )?;
        if !has_state {
            return Err(match tail {
                Some(source) => ReadError::Damaged {
                    path: self.path.clone(),
                    source,
                },
                None => self.foreign(),
            });
        }
        let joints = joints.unwrap_or_else(|| {
            let n: usize = info.get("joint_count").and_then(|v| v.parse().ok()).unwrap_or(0);
            (0..n)
                .map(|i| info.get(&format!("joint.{i}.name")).cloned().unwrap_or_default())
                .collect()
        });
        Ok(FileInfo {
            path: self.path.clone(),
            bytes: self.bytes.len() as u64,
            clean: clean && !recording.is_empty(),
            tail_error: tail.map(|e| e.to_string()),
            info,
            recording,
            joints,
            states,
            time_range_ns: range,
            stats,
            last_stats,
        })
    }

    /// Call `f` with every state message, in file order. A damaged tail ends the walk quietly
    /// (see [`Recording::info`] for it).
    ///
    /// # Errors
    /// [`ReadError::Foreign`], [`ReadError::Decode`], or `f`'s error.
    pub fn for_each_state(
        &self,
        mut f: impl FnMut(&StateRecord) -> Result<(), ReadError>,
    ) -> Result<(), ReadError> {
        let mut index = 0u64;
        let (_, tail, has_state) = self.walk(
            |_, _| {},
            |topic, _, data, _| {
                if topic != Topic::State {
                    return Ok(());
                }
                let s = schema::decode_state(data)
                    .map_err(|e| self.decode_error(schema::STATE_TOPIC, index, e))?;
                index += 1;
                f(&s)
            },
        )?;
        if !has_state {
            return Err(match tail {
                Some(source) => ReadError::Damaged {
                    path: self.path.clone(),
                    source,
                },
                None => self.foreign(),
            });
        }
        Ok(())
    }
}
