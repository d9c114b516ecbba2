//! A run's domain ([`Domain`]): the checked name of its iceoryx2 prefix.

use std::fmt;

/// The domain that runs use unless told otherwise.
pub const DEFAULT_DOMAIN: &str = "formation";

/// The domain of a run: the name of its iceoryx2 prefix (`iox2_<domain>.`). Runs in different
/// domains never meet. 1 to 32 of `A-Z a-z 0-9 _ -`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Domain(String);

/// A domain name that breaks the rule.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("domain `{domain}` is not valid: use 1 to 32 of the characters A-Z a-z 0-9 _ -")]
pub struct InvalidDomain {
    pub domain: String,
}

impl Domain {
    /// The longest domain name.
    pub const MAX_LEN: usize = 32;

    pub fn new(name: &str) -> Result<Self, InvalidDomain> {
        let ok = !name.is_empty()
            && name.len() <= Self::MAX_LEN
            && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if ok { Ok(Self(name.into())) } else { Err(InvalidDomain { domain: name.into() }) }
    }

    /// The domain runs use unless told otherwise: `formation`.
    pub fn default_domain() -> Self {
        Self(DEFAULT_DOMAIN.into())
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix. It ends in '.', a character no domain contains, so that the files
    /// of domain `a` are never mistaken for those of domain `a_b`.
    pub fn prefix(&self) -> String {
        format!("iox2_{}.", self.0)
    }
}

impl fmt::Display for Domain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::str::FromStr for Domain {
    type Err = InvalidDomain;
    fn from_str(s: &str) -> Result<Self, InvalidDomain> {
        Self::new(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domains_follow_the_rule() {
        assert!(Domain::new("formation").is_ok());
        assert!(Domain::new("a-b_C9").is_ok());
        assert!(Domain::new(&"x".repeat(32)).is_ok());
        for bad in ["", "a.b", "a/b", "ä", &"x".repeat(33)] {
            assert_eq!(Domain::new(bad), Err(InvalidDomain { domain: bad.into() }), "{bad}");
        }
        assert_eq!(Domain::new("a").map(|d| d.prefix()), Ok("iox2_a.".into()));
    }

    #[test]
    fn no_domain_prefix_starts_another_domains() {
        let names = ["a", "a_b", "ab", "a-", "formation", "formation2", "Formation"];
        for x in names {
            for y in names.iter().filter(|y| **y != x) {
                let (px, py) = (Domain::new(x).unwrap().prefix(), Domain::new(y).unwrap().prefix());
                assert!(!py.starts_with(&px), "the files of `{y}` ({py}) would be taken for `{x}`'s");
            }
        }
    }

    #[test]
    fn a_domain_reads_back_from_what_it_prints() {
        for name in ["formation", "t123-live-0", "Z_9"] {
            let d = Domain::new(name).unwrap();
            assert_eq!(d.to_string(), name);
            assert_eq!(d.to_string().parse::<Domain>(), Ok(d.clone()));
            assert_eq!(d.as_str(), name);
        }
        assert_eq!(Domain::default_domain().as_str(), DEFAULT_DOMAIN);
        let err = "a b".parse::<Domain>().unwrap_err();
        assert!(err.to_string().contains("`a b`"), "{err}");
    }
}
