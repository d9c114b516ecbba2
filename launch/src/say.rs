//! `say!`: a line on stdout that never panics (a closed pipe, EPIPE, is ignored), for the
//! launcher's own lines; at the bottom of the module graph, as every module may speak.

/// `println!` that ignores a closed standard output (`launch … | head`): the run goes on and
/// writes its folder; only what it would have printed is lost.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}
