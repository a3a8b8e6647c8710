//! MCAP recording the ROS 2 way (the `mcap` crate): `ros2` profile, one `ros2msg` schema per
//! message type with the full text of every type it depends on, `cdr` message encoding (each
//! message exactly as our DDS writers put it on the wire: the 4-byte CDR_LE encapsulation
//! header, then the CDR body), ROS 2 topic names, log and publish times in simulated time,
//! zstd-compressed chunks. [`Recorder`] writes; [`InProcess`] is the observer that makes
//! `cfcs train --record` write the messages the node pair publishes in the same run.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use serde::Serialize;

use crate::msg::RosType;

mod graph;
mod schema;

pub use graph::InProcess;
pub use schema::{definition, schema_text};

/// The brain's default number of decisions between `/cfcs/rules` messages (its `rules_period`
/// parameter), which `cfcs train --record` records with.
pub const DEFAULT_RULES_PERIOD: u64 = 100;

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created.
    #[error("{path}: {source}")]
    Create {
        /// The file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("writing MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be serialised (never expected of our types).
    #[error("serialising {0}")]
    Serialize(String),
    /// A type without a known definition (a bug: every [`RosType`] has one).
    #[error("no message definition for {0}")]
    NoDefinition(String),
}

/// A message as our DDS writers publish it: CDR little-endian, with its encapsulation header.
/// RustDDS serialises with the same `cdr-encoding` serializer (a test of `cfcs-ros` checks the
/// bytes against its adapter).
pub fn cdr_bytes<M: Serialize>(m: &M) -> Result<Vec<u8>, RecordError> {
    let mut out = Vec::with_capacity(std::mem::size_of_val(m) * 2 + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    cdr_encoding::to_writer::<M, byteorder::LittleEndian, _>(&mut out, m)
        .map_err(|e| RecordError::Serialize(format!("{e:?}")))?;
    Ok(out)
}

/// The ROS 2 name of a type, e.g. `sensor_msgs/msg/Range`.
pub fn ros_name<M: RosType>() -> String {
    format!("{}/msg/{}", M::PACKAGE, M::NAME)
}

/// An MCAP file being written.
pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: BTreeMap<String, u16>,
    sequence: BTreeMap<u16, u32>,
    counts: BTreeMap<String, u64>,
    bytes: u64,
}

impl Recorder<std::io::BufWriter<std::fs::File>> {
    /// A recording into the file `path` (created or truncated).
    pub fn create(path: &std::path::Path) -> Result<Self, RecordError> {
        let f = std::fs::File::create(path).map_err(|source| RecordError::Create {
            path: path.display().to_string(),
            source,
        })?;
        Self::new(std::io::BufWriter::new(f))
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// A recording into `w`.
    pub fn new(w: W) -> Result<Self, RecordError> {
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("cfcs-wire ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(w)?;
        Ok(Self {
            writer,
            channels: BTreeMap::new(),
            sequence: BTreeMap::new(),
            counts: BTreeMap::new(),
            bytes: 0,
        })
    }

    fn channel<M: RosType>(&mut self, topic: &str) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let name = ros_name::<M>();
        let text = schema_text(&format!("{}/{}", M::PACKAGE, M::NAME))
            .ok_or_else(|| RecordError::NoDefinition(name.clone()))?;
        let schema = self.writer.add_schema(&name, "ros2msg", text.as_bytes())?;
        let id = self
            .writer
            .add_channel(schema, topic, "cdr", &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Writes `msg` on `topic` (a ROS 2 name, e.g. `/ir0`) at simulated time `nanos`.
    pub fn write<M: RosType + Serialize>(
        &mut self,
        topic: &str,
        msg: &M,
        nanos: u64,
    ) -> Result<(), RecordError> {
        let data = cdr_bytes(msg)?;
        self.write_bytes::<M>(topic, &data, nanos)
    }

    /// Writes an already serialised message (as [`cdr_bytes`] makes them).
    pub fn write_bytes<M: RosType>(
        &mut self,
        topic: &str,
        data: &[u8],
        nanos: u64,
    ) -> Result<(), RecordError> {
        let channel_id = self.channel::<M>(topic)?;
        let seq = self.sequence.entry(channel_id).or_default();
        *seq += 1;
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence: *seq,
                log_time: nanos,
                publish_time: nanos,
            },
            data,
        )?;
        *self.counts.entry(topic.to_string()).or_default() += 1;
        self.bytes += data.len() as u64;
        Ok(())
    }

    /// Messages written so far, per topic.
    pub fn counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// Ends the file (summary, indexes) and returns the counts per topic and the bytes of
    /// message data before compression.
    pub fn finish(mut self) -> Result<(BTreeMap<String, u64>, u64), RecordError> {
        self.writer.finish()?;
        Ok((self.counts, self.bytes))
    }

    /// Ends the file and returns what it was written into.
    pub fn into_inner(mut self) -> Result<W, RecordError> {
        self.writer.finish()?;
        Ok(self.writer.into_inner())
    }
}
