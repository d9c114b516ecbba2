//! Checked identifiers: a robot's 1-based id ([`RobotId`]) and a run's domain ([`Domain`]), so that
//! the rules for each live in one place.

use std::fmt;

/// A robot's id: 1, 2, 3, … in the scenario's `[[robots]]` order. Robot `id` is at index
/// `id - 1` of every per-robot array; [`RobotId::index`] and [`RobotId::from_index`] are the only
/// places that convert.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RobotId(u32);

/// An id outside the run's robots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("robot {id} does not exist: the run has robots 1 to {count}")]
pub struct UnknownRobot {
    pub id: u32,
    pub count: u32,
}

impl RobotId {
    /// Robot `id` of a run of `count` robots.
    pub fn new(id: u32, count: u32) -> Result<Self, UnknownRobot> {
        if id >= 1 && id <= count { Ok(Self(id)) } else { Err(UnknownRobot { id, count }) }
    }

    /// The robot at `index` of a per-robot array (index 0 is robot 1).
    pub fn from_index(index: usize) -> Self {
        // Formations hold at most MAX_ROBOTS (16) robots, so the index always fits.
        Self(index as u32 + 1)
    }

    /// Every robot of a run of `count` robots, in order.
    pub fn all(count: usize) -> impl Iterator<Item = RobotId> {
        (0..count).map(Self::from_index)
    }

    /// The 1-based id.
    pub fn get(self) -> u32 {
        self.0
    }

    /// The index of this robot in a per-robot array.
    pub fn index(self) -> usize {
        self.0 as usize - 1
    }
}

impl fmt::Display for RobotId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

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
        Self(crate::ipc::DEFAULT_DOMAIN.into())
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
    fn robot_ids_are_one_based_and_bounded() {
        assert_eq!(RobotId::new(1, 3).map(RobotId::index), Ok(0));
        assert_eq!(RobotId::new(3, 3).map(RobotId::get), Ok(3));
        assert_eq!(RobotId::new(0, 3), Err(UnknownRobot { id: 0, count: 3 }));
        assert_eq!(RobotId::new(4, 3), Err(UnknownRobot { id: 4, count: 3 }));
        assert_eq!(RobotId::all(3).map(RobotId::get).collect::<Vec<_>>(), [1, 2, 3]);
        assert_eq!(RobotId::from_index(2).to_string(), "3");
    }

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
}
