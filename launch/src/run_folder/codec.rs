//! The one bincode configuration of the project and its entry points: `run.bin` (serde values) and
//! the benchmark's baseline transport and payload sweep (bincode-derived messages).

use std::io::{Read, Write};

/// Standard bincode: little-endian, variable-length integers.
fn config() -> impl bincode::config::Config {
    bincode::config::standard()
}

/// Appends the encoding of `value` to `out`.
pub fn encode_into<T: bincode::Encode + ?Sized>(
    value: &T,
    out: &mut Vec<u8>,
) -> Result<usize, bincode::error::EncodeError> {
    bincode::encode_into_std_write(value, out, config())
}

/// Decodes one value from the start of `bytes`; returns it with the bytes it took.
pub fn decode<T: bincode::Decode<()>>(bytes: &[u8]) -> Result<(T, usize), bincode::error::DecodeError> {
    bincode::decode_from_slice(bytes, config())
}

/// Writes a serde value (the recording's header and frames).
pub fn write_serde<T: serde::Serialize, W: Write>(
    value: &T,
    out: &mut W,
) -> Result<usize, bincode::error::EncodeError> {
    bincode::serde::encode_into_std_write(value, out, config())
}

/// Reads a serde value written by [`write_serde`].
pub fn read_serde<T: serde::de::DeserializeOwned, R: Read>(input: &mut R) -> Result<T, bincode::error::DecodeError> {
    bincode::serde::decode_from_std_read(input, config())
}
