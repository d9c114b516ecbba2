//! A controller's own parameters (`[[robots]] params = { … }`, `launch --param ID.KEY=VALUE`):
//! a table of keys the scenario does not interpret, handed to the robot's agent as JSON
//! (`--params '{…}'`), bounded in size and depth.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The most bytes of one robot's parameters as JSON.
pub const MAX_PARAMS_BYTES: usize = 4096;
/// The longest key.
pub const MAX_KEY_BYTES: usize = 64;

/// One robot's parameters: a JSON object, kept as its text (which is what the agent gets). In a
/// scenario file (or any human-readable format) it is a table; in `run.bin` (bincode) its text.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Params(String);

/// Why parameters are refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamsError {
    #[error("{field}: {why}")]
    Bad { field: String, why: String },
}

impl Params {
    /// No parameters.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty() || self.0 == "{}"
    }

    /// The JSON text of the object (`{}` when empty).
    pub fn json(&self) -> &str {
        if self.0.is_empty() { "{}" } else { &self.0 }
    }

    /// The parameters as a JSON object.
    pub fn object(&self) -> serde_json::Map<String, serde_json::Value> {
        serde_json::from_str(self.json()).unwrap_or_default()
    }

    /// Parameters from a JSON object, checked (`field` names them in errors).
    pub fn from_object(field: &str, object: serde_json::Map<String, serde_json::Value>) -> Result<Self, ParamsError> {
        let bad = |why: String| ParamsError::Bad { field: field.to_string(), why };
        for key in object.keys() {
            let ok = !key.is_empty()
                && key.len() <= MAX_KEY_BYTES
                && key.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
            if !ok {
                return Err(bad(format!(
                    "the key `{}` is not 1 to {MAX_KEY_BYTES} of A-Z a-z 0-9 _ -",
                    crate::name::printable(key)
                )));
            }
        }
        if object.is_empty() {
            return Ok(Self::default());
        }
        let text = serde_json::Value::Object(object).to_string();
        if text.len() > MAX_PARAMS_BYTES {
            return Err(bad(format!("{} bytes as JSON, at most {MAX_PARAMS_BYTES}", text.len())));
        }
        Ok(Self(text))
    }

    /// Sets `key` to `value` (a TOML value, as `--param ID.KEY=VALUE` writes it; a bare word is a
    /// string).
    pub fn set(&self, field: &str, key: &str, value: &str) -> Result<Self, ParamsError> {
        let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let json = serde_json::to_value(parsed)
            .map_err(|e| ParamsError::Bad { field: field.to_string(), why: e.to_string() })?;
        let mut object = self.object();
        object.insert(key.to_string(), json);
        Self::from_object(field, object)
    }
}

impl Serialize for Params {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if s.is_human_readable() { self.object().serialize(s) } else { s.serialize_str(self.json()) }
    }
}

impl<'de> Deserialize<'de> for Params {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let object = if d.is_human_readable() {
            serde_json::Map::<String, serde_json::Value>::deserialize(d)?
        } else {
            let text = String::deserialize(d)?;
            if text.len() > MAX_PARAMS_BYTES {
                return Err(D::Error::custom(format!("params: {} bytes, at most {MAX_PARAMS_BYTES}", text.len())));
            }
            serde_json::from_str(&text).map_err(|e| D::Error::custom(format!("params: {e}")))?
        };
        Params::from_object("`params`", object).map_err(D::Error::custom)
    }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn params_read_from_toml_set_from_the_command_line_and_cross_bincode() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct R {
            #[serde(default)]
            params: Params,
        }
        let r: R = toml::from_str("params = { damping = 0.3, name = \"x\" }").unwrap();
        assert_eq!(r.params.json(), r#"{"damping":0.3,"name":"x"}"#);
        let p = r.params.set("--param 2.damping", "damping", "0.5").unwrap().set("--param", "mode", "fast").unwrap();
        assert_eq!(p.json(), r#"{"damping":0.5,"mode":"fast","name":"x"}"#);
        let bytes = bincode::serde::encode_to_vec(&R { params: p.clone() }, bincode::config::standard()).unwrap();
        let (back, _): (R, _) = bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).unwrap();
        assert_eq!(back.params, p);
        assert_eq!(toml::to_string(&back).unwrap().trim(), "[params]\ndamping = 0.5\nmode = \"fast\"\nname = \"x\"");
        assert!(R { params: Params::default() }.params.is_empty());
        let e = Params::default().set("--param 2.a b", "a b", "1").unwrap_err().to_string();
        assert!(e.contains("--param 2.a b") && e.contains("`a b`"), "{e}");
        let long = format!("\"{}\"", "x".repeat(MAX_PARAMS_BYTES));
        assert!(Params::default().set("--param", "k", &long).unwrap_err().to_string().contains("at most 4096"));
    }
}
