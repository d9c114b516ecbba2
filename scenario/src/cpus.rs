//! Where a run's processes execute, as asked for: `--cpus LIST|auto` or the scenario's top-level
//! `cpus` key (`cpus = "auto"`, `cpus = "1"`, `cpus = "0,2-3"` or `cpus = [0, 1]`). Only the
//! syntax is checked here; whether the CPUs exist is the launcher's check (it knows the machine).

/// The largest CPU number a request may name (the kernel's `CPU_SETSIZE` is 1024).
pub const MAX_CPU: u32 = 1023;

/// A placement request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Cpus {
    /// The launcher picks (see the launcher's `placement` module for the rule).
    Auto,
    /// Every process may run on these CPUs only (sorted, no repeats, never empty).
    List(Vec<u32>),
}

/// Why a placement request cannot be read: names the value and says why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{value}` is not a CPU list: {why} (use `auto`, or CPU numbers and ranges such as `1` or `0,2-3`)")]
pub struct CpusError {
    pub value: String,
    pub why: String,
}

impl Cpus {
    /// A list from numbers (sorted, repeats removed); refuses an empty list and numbers above
    /// [`MAX_CPU`].
    pub fn from_list(mut cpus: Vec<u32>, shown: &str) -> Result<Self, CpusError> {
        let err = |why: String| CpusError { value: shown.to_string(), why };
        if cpus.is_empty() {
            return Err(err("it names no CPU".into()));
        }
        if let Some(&c) = cpus.iter().find(|&&c| c > MAX_CPU) {
            return Err(err(format!("CPU {c} is above {MAX_CPU}")));
        }
        cpus.sort_unstable();
        cpus.dedup();
        Ok(Self::List(cpus))
    }

    /// The list, or `None` for `auto`.
    pub fn list(&self) -> Option<&[u32]> {
        match self {
            Self::Auto => None,
            Self::List(l) => Some(l),
        }
    }
}

impl std::str::FromStr for Cpus {
    type Err = CpusError;
    fn from_str(s: &str) -> Result<Self, CpusError> {
        let t = s.trim();
        if t == "auto" {
            return Ok(Self::Auto);
        }
        let err = |why: String| CpusError { value: s.to_string(), why };
        let num = |x: &str| x.trim().parse::<u32>().map_err(|_| err(format!("`{}` is not a CPU number", x.trim())));
        let mut cpus = Vec::new();
        for part in t.split(',') {
            match part.split_once('-') {
                Some((a, b)) => {
                    let (a, b) = (num(a)?, num(b)?);
                    if a > b {
                        return Err(err(format!("the range `{}` runs backwards", part.trim())));
                    }
                    if b > MAX_CPU {
                        return Err(err(format!("CPU {b} is above {MAX_CPU}")));
                    }
                    cpus.extend(a..=b);
                }
                None => cpus.push(num(part)?),
            }
        }
        Self::from_list(cpus, s)
    }
}

impl std::fmt::Display for Cpus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Auto => write!(f, "auto"),
            Self::List(l) => write!(f, "{}", format_list(l)),
        }
    }
}

/// `[0, 1, 2, 5]` as `0-2,5`.
pub fn format_list(cpus: &[u32]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let mut j = i;
        while j + 1 < cpus.len() && cpus[j + 1] == cpus[j] + 1 {
            j += 1;
        }
        out.push(if j > i { format!("{}-{}", cpus[i], cpus[j]) } else { cpus[i].to_string() });
        i = j + 1;
    }
    out.join(",")
}

/// The scenario's `cpus` value as TOML gives it: a string (`"auto"`, `"0,2-3"`) or an array of
/// CPU numbers.
pub fn from_toml(value: &toml::Value) -> Result<Cpus, CpusError> {
    let shown = value.to_string();
    match value {
        toml::Value::String(s) => s.parse().map_err(|e: CpusError| CpusError { value: shown, why: e.why }),
        toml::Value::Array(items) => {
            let mut cpus = Vec::with_capacity(items.len());
            for item in items {
                match item.as_integer().and_then(|i| u32::try_from(i).ok()) {
                    Some(c) => cpus.push(c),
                    None => return Err(CpusError { value: shown, why: format!("`{item}` is not a CPU number") }),
                }
            }
            Cpus::from_list(cpus, &shown)
        }
        other => Err(CpusError {
            value: shown.clone(),
            why: format!("a {} is neither a string nor a list", other.type_str()),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_ranges_and_auto_parse() {
        assert_eq!("auto".parse(), Ok(Cpus::Auto));
        assert_eq!("1".parse(), Ok(Cpus::List(vec![1])));
        assert_eq!(" 3,0-1,1 ".parse(), Ok(Cpus::List(vec![0, 1, 3])));
        assert_eq!(format_list(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        for bad in ["", "x", "1-", "3-1", "1,,2", "2000", "0-5000", "-1"] {
            let e = bad.parse::<Cpus>().unwrap_err();
            assert_eq!(e.value, bad);
            assert!(e.to_string().contains(&format!("`{bad}`")), "{e}");
        }
    }

    #[test]
    fn toml_values() {
        let v = |s: &str| s.parse::<toml::Table>().unwrap()["cpus"].clone();
        assert_eq!(from_toml(&v("cpus = [1, 0]")), Ok(Cpus::List(vec![0, 1])));
        assert_eq!(from_toml(&v("cpus = \"auto\"")), Ok(Cpus::Auto));
        assert!(from_toml(&v("cpus = [-1]")).unwrap_err().to_string().contains("[-1]"));
        assert!(from_toml(&v("cpus = []")).is_err());
        assert!(from_toml(&v("cpus = 1.5")).is_err());
    }
}
