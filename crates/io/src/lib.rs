//! Files in and out: MCAP recordings ([`recording`]: write, read, recover), IMU CSVs ([`csv`]),
//! the one input stream every offline tool reads ([`input`]) and outputs that are written whole
//! or not at all ([`files`]).

pub mod csv;
pub mod files;
pub mod input;
pub mod recording;
pub mod scan;

pub use csv::{CsvError, CsvReader, CsvSample, OutOfRange};
pub use files::{
    StdoutClosed, is_stdio, is_stdout_closed, print, refuse_overwriting_inputs, write_atomically,
    write_atomically_with, write_output,
};
pub use input::{
    Arrays, Input, InputSample, InputSummary, ReadOptions, read_input, stream_arrays, stream_input,
    stream_input_threaded,
};
pub use recording::{
    Compression, MessageRef, RecordedMessage, Recording, RecordingError, RecordingWriter,
    Recovered, WriterOptions, part_path, recover, unit_session,
};
