//! No TCP link of the bridge lingers on close. Zenoh's TCP links ask for `SO_LINGER` of 10 s
//! (`zenoh-link-tcp`, a value fixed when that crate is compiled), and with it close(2) of a
//! socket whose peer went silent blocks its thread until the peer acknowledges the FIN, or 10 s.
//! Zenoh drops the link of a handshake that timed out on its one acceptor thread: five idle
//! connections from a host that then went silent held that thread in the kernel (`wait_woken`)
//! for 10 s each, and every joined bridge lost the run's host (issue 26, item 9).
//!
//! This program's `setsockopt` takes the place of the C library's (a definition in the program
//! itself is what its calls link to) and leaves `SO_LINGER` as the kernel has it: off. close(2)
//! then returns at once, and the kernel still sends what is queued, and the FIN, after it. Every
//! other option goes to the kernel unchanged.

use libc::{c_int, c_void, socklen_t};
use std::sync::atomic::{AtomicU64, Ordering};

/// `SO_LINGER` requests left out so far.
static LEFT_OUT: AtomicU64 = AtomicU64::new(0);

/// setsockopt(2), without `SO_LINGER` (which returns 0 and changes nothing).
///
/// # Safety
///
/// As setsockopt(2): `value` points to `len` readable bytes (the kernel checks the rest).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn setsockopt(
    fd: c_int,
    level: c_int,
    name: c_int,
    value: *const c_void,
    len: socklen_t,
) -> c_int {
    if level == libc::SOL_SOCKET && name == libc::SO_LINGER {
        LEFT_OUT.fetch_add(1, Ordering::Relaxed);
        return 0;
    }
    // SAFETY: the caller's arguments go to the kernel as the C library's wrapper passes them;
    // the kernel reads at most `len` bytes at `value` and sets errno on failure.
    unsafe { libc::syscall(libc::SYS_setsockopt, fd, level, name, value, len) as c_int }
}

/// How many `SO_LINGER` requests were left out since the process started.
pub fn left_out() -> u64 {
    LEFT_OUT.load(Ordering::Relaxed)
}

/// Whether this program's calls to setsockopt reach the definition above: a TCP socket asked
/// for a linger of 10 s keeps lingering off.
pub fn in_place() -> bool {
    // SAFETY: a new socket of ours, closed below; setsockopt and getsockopt read and write one
    // `linger` that lives for the calls.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_STREAM | libc::SOCK_CLOEXEC, 0);
        if fd < 0 {
            return false;
        }
        let ask = libc::linger { l_onoff: 1, l_linger: 10 };
        let size = std::mem::size_of::<libc::linger>() as socklen_t;
        let set = setsockopt_linked(fd, libc::SOL_SOCKET, libc::SO_LINGER, (&raw const ask).cast(), size);
        let mut got = libc::linger { l_onoff: -1, l_linger: -1 };
        let mut len = size;
        let read = libc::getsockopt(fd, libc::SOL_SOCKET, libc::SO_LINGER, (&raw mut got).cast(), &mut len);
        libc::close(fd);
        set == 0 && read == 0 && got.l_onoff == 0
    }
}

/// setsockopt as every other crate calls it: through the C declaration, which the linker binds to
/// this program's definition when it is in place.
unsafe fn setsockopt_linked(fd: c_int, level: c_int, name: c_int, value: *const c_void, len: socklen_t) -> c_int {
    // SAFETY: as the caller's.
    unsafe { libc::setsockopt(fd, level, name, value, len) }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn sockets_never_linger_and_other_options_are_set() {
        assert!(in_place(), "setsockopt is the C library's: SO_LINGER would be set");
        assert!(left_out() >= 1);
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let s = std::net::TcpStream::connect(listener.local_addr().unwrap()).unwrap();
        // Through std's own setsockopt: other options are the kernel's to set.
        s.set_nodelay(true).unwrap();
        assert!(s.nodelay().unwrap());
        s.set_ttl(17).unwrap();
        assert_eq!(s.ttl().unwrap(), 17);
    }
}
