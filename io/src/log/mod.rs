//! The run log: one MCAP file per run.
//!
//! The real-time thread hands a fixed-size [`Record`] per tick (and [`Event`]s) to a
//! [`LogProducer`]: two lock-free `ArrayQueue`s; a push never blocks nor allocates, and a full
//! queue counts a drop. A [`LogWriter`] thread polls the queues and writes the MCAP file:
//!
//! - one channel per [`LogChannel`] (`/references`, `/commands`, `/feedback`,
//!   `/contact_forces`, `/state`, `/timing`, `/events`), JSON messages (`json`) with a JSON
//!   Schema each (`jsonschema`), so Foxglove and PlotJuggler plot them; `log_time` is the run's
//!   start (Unix ns) plus the record's time;
//! - the rig and test files as attachments, a `run` metadata record (rig name, start time,
//!   versions);
//! - lz4-compressed chunks, closed at least every `flush_interval` (0.5 s by default), so a
//!   run cut short loses at most that much; [`LogWriter::finish`] writes the summary and footer.
//!
//! [`read`] reads a file back (summary, records, events, attachments) and [`export_csv`] writes
//! one CSV per channel.

mod export;
mod reader;
mod record;
mod schema;
mod writer;

pub use export::{export_csv, write_csv};
pub use reader::{
    AttachmentInfo, ChannelSummary, LogFile, LogMessage, LogSummary, Messages, read, recover,
};
pub use record::{ControllerState, EVENT_TEXT_CAPACITY, Event, EventKind, EventText, Record};
pub use schema::{Cell, Field, FieldKind, LogChannel};
pub use writer::{
    Attachment, DEFAULT_EVENT_CAPACITY, DEFAULT_RECORD_CAPACITY, LogProducer, LogReport, LogWriter,
    RunInfo, WriterOptions,
};

use std::path::PathBuf;

/// The log format written in the metadata, bumped when a channel, a field or an event kind is
/// added or changes meaning. 2: the `backend` event kind (what the drives' bus reported).
pub const FORMAT: &str = "rig-log/2";

/// What can go wrong writing or reading a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: MCAP: {source}")]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("{path}: {topic} message {index}: {what}")]
    BadMessage {
        path: PathBuf,
        topic: String,
        index: u64,
        what: String,
    },
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
    #[error("{path}: CSV: {source}")]
    Csv {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    #[error("the log queues already feed a writer")]
    AlreadyAttached,
    #[error("{path}: the log writer thread panicked")]
    WriterPanicked { path: PathBuf },
    #[error("{path}: finishing the log failed earlier: {what}")]
    FinishFailed { path: PathBuf, what: String },
}
