//! A robot's checked 1-based id ([`RobotId`]): the one place that converts between ids and the
//! indices of per-robot arrays.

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
    ///
    /// ```
    /// use messages::RobotId;
    /// let r = RobotId::new(2, 3).unwrap();
    /// assert_eq!((r.get(), r.index()), (2, 1));
    /// assert!(RobotId::new(4, 3).is_err());
    /// ```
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
}
