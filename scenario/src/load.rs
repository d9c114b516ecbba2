//! Reading a scenario: the file (bounded, regular files only), the pre-scan of its text for the
//! keys serde cannot type (`cpus`, `events`), and the TOML parse.

use crate::error::ScenarioError;
use crate::limits;
use crate::name;
use crate::spec::{DEFAULT_SCENARIO_TOML, Scenario};
use messages::launch_to_all::EventKind;
use std::path::Path;

/// A key taken out of a scenario's text: the text without it, and its value (parsed, and as
/// written); the error is the value as written and why it does not parse.
type Taken<'t> = Result<(std::borrow::Cow<'t, str>, Option<(toml::Value, String)>), (String, String)>;

/// Takes the top-level key `name` out of a scenario's text: its value (as TOML), and the text with
/// the key and value blanked (spaces, newlines kept, so that error positions in the rest stay
/// right). Text that does not parse is handed on untouched for the scenario parser to report.
fn take_key<'t>(text: &'t str, name: &str) -> Taken<'t> {
    let Ok(doc) = toml::de::DeTable::parse(text) else { return Ok((text.into(), None)) };
    let Some((key, value)) = doc.get_ref().iter().find(|(k, _)| k.get_ref().as_ref() == name) else {
        return Ok((text.into(), None));
    };
    let (span, value_span) = (key.span().start..value.span().end, value.span());
    let shown = text[value_span.clone()].to_string();
    let mut parsed: toml::Table = format!("{name} = {shown}").parse().map_err(|e| (shown.clone(), format!("{e}")))?;
    let value = parsed.remove(name).ok_or_else(|| (shown.clone(), format!("no value for `{name}`")))?;
    let mut blanked = text.to_string();
    let spaces: String = text[span.clone()].chars().map(|c| if c == '\n' { '\n' } else { ' ' }).collect();
    blanked.replace_range(span, &spaces);
    Ok((blanked.into(), Some((value, shown))))
}

/// The top-level `cpus` key, taken out of the text (see [`take_key`]).
fn take_cpus(text: &str) -> Result<(std::borrow::Cow<'_, str>, Option<crate::cpus::Cpus>), ScenarioError> {
    let bad = |value: &str, why: String| ScenarioError::Cpus { value: value.to_string(), why };
    let (text, found) = take_key(text, "cpus").map_err(|(value, why)| bad(&value, why))?;
    let Some((value, shown)) = found else { return Ok((text, None)) };
    let cpus = crate::cpus::from_toml(&value).map_err(|e| bad(&shown, e.why))?;
    Ok((text, Some(cpus)))
}

/// The top-level `events` key, taken out of the text (see [`take_key`]).
fn take_events(text: &str) -> Result<(std::borrow::Cow<'_, str>, Option<EventKind>), ScenarioError> {
    let bad = |value: &str, why: String| ScenarioError::Events { value: value.to_string(), why };
    let (text, found) = take_key(text, "events").map_err(|(value, why)| bad(&value, why))?;
    let Some((value, shown)) = found else { return Ok((text, None)) };
    let kind = value.as_str().ok_or_else(|| bad(&shown, "not a string".into()))?;
    let kind = kind.parse::<EventKind>().map_err(|why| bad(&shown, why))?;
    Ok((text, Some(kind)))
}

impl Scenario {
    /// Parses TOML text; `origin` names it in errors (a path, or "default"). Does not validate.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let (text, cpus) = take_cpus(text)?;
        let (text, events) = take_events(&text)?;
        let mut s: Scenario = toml::from_str(&text)
            // The message quotes the file: its control characters are escaped before it is printed.
            .map_err(|e| ScenarioError::Parse {
                origin: origin.into(),
                message: name::printable_lines(&e.to_string()),
            })?;
        s.cpus = cpus;
        s.events = events;
        if s.name.is_none() {
            s.name = Some(
                Path::new(origin)
                    .file_stem()
                    .map(|x| x.to_string_lossy().into_owned())
                    .unwrap_or_else(|| origin.into()),
            );
        }
        Ok(s)
    }

    /// Reads (at most [`limits::MAX_SCENARIO_BYTES`] of a regular file), parses, resolves and
    /// validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = read_capped(path)?;
        let mut s = Self::from_toml_str(&text, &path.display().to_string())?;
        s.resolve()?;
        s.validate()?;
        Ok(s)
    }

    /// The paper's Section 4 scenario (ERRATA §5).
    // The default scenario is compiled in, and a unit test parses, resolves and validates it.
    #[allow(clippy::expect_used)]
    pub fn default_scenario() -> Self {
        let mut s = Self::from_toml_str(DEFAULT_SCENARIO_TOML, "default").expect("the default scenario parses");
        s.resolve().expect("the default scenario resolves");
        s.validate().expect("the default scenario is valid");
        s
    }
}

/// The text of the scenario file at `path`: a regular file of at most
/// [`limits::MAX_SCENARIO_BYTES`], read without blocking on a FIFO and without reading a device
/// (`/dev/zero` would never end).
fn read_capped(path: &Path) -> Result<String, ScenarioError> {
    use std::io::Read;
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    let shown = || path.display().to_string();
    let read_err = |e: std::io::Error| ScenarioError::Read { path: shown(), message: e.to_string() };
    let file = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path).map_err(read_err)?;
    let kind = file.metadata().map_err(read_err)?.file_type();
    if !kind.is_file() {
        let kind = if kind.is_dir() {
            "a directory"
        } else if kind.is_fifo() {
            "a FIFO"
        } else if kind.is_char_device() {
            "a character device"
        } else if kind.is_block_device() {
            "a block device"
        } else if kind.is_socket() {
            "a socket"
        } else {
            "not a file"
        };
        return Err(ScenarioError::NotAFile { path: shown(), kind });
    }
    let mut bytes = Vec::new();
    file.take(limits::MAX_SCENARIO_BYTES + 1).read_to_end(&mut bytes).map_err(read_err)?;
    if bytes.len() as u64 > limits::MAX_SCENARIO_BYTES {
        return Err(ScenarioError::TooLarge { path: shown(), max: limits::MAX_SCENARIO_BYTES });
    }
    String::from_utf8(bytes)
        .map_err(|e| ScenarioError::Read { path: shown(), message: format!("it is not UTF-8 text ({e})") })
}
