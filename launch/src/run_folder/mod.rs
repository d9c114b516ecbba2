//! The run folder: the recording (`run.bin`, through the one bincode codec), the files made from
//! it in the order of their worth (`summary.json` with its counts, the CSV tables, `run.mcap`, the
//! figures from bounded series), each written whole through a temporary file and a rename, and
//! `resources.json` (where each process ran). `launch report DIR` rebuilds every file from
//! `run.bin` alone. A termination request stops the writing short ([`cancel`]).

pub mod atomic;
pub mod cancel;
pub mod codec;
pub mod counts;
pub mod figures;
pub mod folder;
pub mod names;
pub mod recording;
pub mod resources;
pub mod series;
pub mod summary;
pub mod tables;
