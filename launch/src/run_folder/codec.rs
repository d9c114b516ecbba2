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

/// The most bytes one value read by [`read_serde`] may claim for its texts and lists (a header
/// or a frame of `run.bin` takes a few KiB): a damaged or crafted length (2⁶²) is an error, not an
/// allocation that aborts the process.
pub const READ_LIMIT: usize = 16 << 20;

/// Reads a serde value written by [`write_serde`], claiming at most [`READ_LIMIT`] bytes.
pub fn read_serde<T: serde::de::DeserializeOwned, R: Read>(input: &mut R) -> Result<T, bincode::error::DecodeError> {
    bincode::serde::decode_from_std_read(input, bincode::config::standard().with_limit::<READ_LIMIT>())
}

/// A decoding error in words, as a sentence ends.
pub fn decode_words(e: &bincode::error::DecodeError) -> String {
    use bincode::error::DecodeError as E;
    match e {
        E::LimitExceeded => format!(
            "a length in it claims more than the {} MiB one value may hold (a damaged or crafted file)",
            READ_LIMIT >> 20
        ),
        E::UnexpectedEnd { .. } => "it ends inside a value".into(),
        E::Utf8 { .. } => "a text in it is not UTF-8".into(),
        E::Io { inner, .. } => crate::run_folder::atomic::words(inner),
        E::OtherString(s) => s.clone(),
        other => format!("{other:?}"),
    }
}
