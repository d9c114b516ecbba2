//! A program the run starts as given by the user (a robot's `agent`, the plant's external model):
//! the one check of its argv ([`agent_program_problem`]) that the scenario, the launcher's
//! `--agent` and `--plant-model` and the bridge share.

/// The most arguments of a robot's `agent` program, and the longest one, bytes.
pub const MAX_AGENT_ARGS: usize = 64;
pub const MAX_AGENT_ARG_LEN: usize = 4096;

/// Why a robot's `agent` program cannot be run as given; `None` when it can.
pub fn agent_program_problem(argv: &[String]) -> Option<String> {
    if argv.is_empty() || argv[0].is_empty() {
        return Some("the program is empty: give its argv, such as [\"python3\", \"my_agent.py\"]".into());
    }
    if argv.len() > MAX_AGENT_ARGS {
        return Some(format!("{} arguments; at most {MAX_AGENT_ARGS}", argv.len()));
    }
    if let Some(a) = argv.iter().find(|a| a.len() > MAX_AGENT_ARG_LEN) {
        return Some(format!("an argument of {} bytes; at most {MAX_AGENT_ARG_LEN}", a.len()));
    }
    if argv.iter().any(|a| a.contains('\0')) {
        return Some("an argument holds a NUL character".into());
    }
    None
}
