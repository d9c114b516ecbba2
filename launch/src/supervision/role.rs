//! Which process of a run a child is: the plant, its external model program, agent N or the bridge.

/// Which process a child is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Plant,
    /// The program of the user's that is the plant's model (`[plant] model = "external"`).
    Model,
    Agent(u32),
    /// The Zenoh bridge to agents on other hosts (`--remote`).
    Bridge,
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Role::Plant => write!(f, "plant"),
            Role::Model => write!(f, "plant model"),
            Role::Agent(id) => write!(f, "agent {id}"),
            Role::Bridge => write!(f, "bridge"),
        }
    }
}
