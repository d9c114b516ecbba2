//! The `futex_floor` transport: the cycle's samples written raw into one shared-memory mapping
//! (`/dev/shm/formation-futex-<domain>`), each process woken by a futex, the cheapest wake-up the
//! kernel has. The same processes, loops and messages as the system (the plant's `Cycle` over a
//! [`FutexPlantBus`], the agent's `serve` over a [`FutexAgentBus`]): the physical limit of the
//! cycle on this machine.
//!
//! Layout: one single-producer single-consumer ring per direction and robot (ticks, frames,
//! sensing per robot, commands per robot) and one doorbell per process (a futex word counting
//! rings, and a flag saying its owner sleeps, so that a send makes the `FUTEX_WAKE` system call
//! only when someone sleeps). An all-zero mapping is the empty state.

use super::sockets::RawBytes;
use ipc::Domain;
use ipc::Wake;
use ipc::monotonic_ns;
use messages::MAX_ROBOTS;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::Frame;
use std::cell::UnsafeCell;
use std::mem::MaybeUninit;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Slots per ring: the cycle has at most one message in flight per ring.
const RING: u64 = 4;

/// One process's futex word and sleep flag, on its own cache line.
#[repr(C, align(64))]
struct Doorbell {
    rings: AtomicU32,
    sleeping: AtomicU32,
    /// Set while the owner has the board mapped (the launcher's readiness check; the plant's
    /// view of which agents are there), cleared when its end is dropped.
    ready: AtomicU32,
    /// The owner's process id (a killed owner cannot clear `ready`).
    pid: AtomicU32,
}

/// A single-producer single-consumer ring of raw values.
#[repr(C, align(64))]
struct Ring<T> {
    head: AtomicU64,
    _pad: [u8; 56],
    tail: AtomicU64,
    _pad2: [u8; 56],
    slots: [UnsafeCell<MaybeUninit<T>>; RING as usize],
}

impl<T: RawBytes> Ring<T> {
    /// Producer: appends `v`; `false` (dropped) when the ring is full.
    fn push(&self, v: T) -> bool {
        let h = self.head.load(Ordering::Relaxed);
        if h - self.tail.load(Ordering::Acquire) >= RING {
            return false;
        }
        // SAFETY: slot h is not visible to the consumer until head moves past it, and only this
        // (single) producer writes it.
        unsafe { (*self.slots[(h % RING) as usize].get()).write(v) };
        self.head.store(h + 1, Ordering::Release);
        true
    }

    /// Consumer: the oldest value, if any.
    fn pop(&self) -> Option<T> {
        let t = self.tail.load(Ordering::Relaxed);
        if t == self.head.load(Ordering::Acquire) {
            return None;
        }
        // SAFETY: the producer published slot t (Release on head, Acquire above) and does not
        // touch it again until tail moves past it; `T: RawBytes` is valid for any bytes.
        let v = unsafe { (*self.slots[(t % RING) as usize].get()).assume_init_read() };
        self.tail.store(t + 1, Ordering::Release);
        Some(v)
    }

    fn is_empty(&self) -> bool {
        self.tail.load(Ordering::Relaxed) == self.head.load(Ordering::Acquire)
    }
}

/// Doorbell indices: the launcher, the plant, then agent i + 1 at 2 + i.
const LAUNCH: usize = 0;
const PLANT: usize = 1;

/// Everything of the cycle, in the mapping.
#[repr(C)]
struct Board {
    bells: [Doorbell; 2 + MAX_ROBOTS],
    ticks: Ring<Tick>,
    frames: Ring<Frame>,
    sensing: [Ring<Sensing>; MAX_ROBOTS],
    commands: [Ring<WheelCommand>; MAX_ROBOTS],
}

/// The mapping's file for `domain`.
pub fn board_path(domain: &Domain) -> PathBuf {
    PathBuf::from("/dev/shm").join(format!("formation-futex-{}", domain.as_str()))
}

/// Removes the mapping's file of `domain`.
pub fn remove_board(domain: &Domain) {
    let _ = std::fs::remove_file(board_path(domain));
}

/// This process's mapping of a domain's board.
pub struct Mapped {
    ptr: *mut Board,
}

impl Mapped {
    /// The launcher: creates (or empties) the board file and maps it.
    pub fn create(domain: &Domain) -> std::io::Result<Self> {
        let path = board_path(domain);
        let _ = std::fs::remove_file(&path);
        let file = std::fs::OpenOptions::new().read(true).write(true).create_new(true).open(&path)?;
        file.set_len(std::mem::size_of::<Board>() as u64)?;
        Self::map(&file)
    }

    /// A peer: maps the board the launcher created, waiting up to `timeout` for it.
    pub fn open(domain: &Domain, timeout: Duration) -> std::io::Result<Self> {
        let path = board_path(domain);
        let start = Instant::now();
        loop {
            match std::fs::OpenOptions::new().read(true).write(true).open(&path) {
                Ok(f) if f.metadata()?.len() >= std::mem::size_of::<Board>() as u64 => return Self::map(&f),
                Err(e) if start.elapsed() >= timeout => return Err(e),
                _ if start.elapsed() >= timeout => return Err(std::io::ErrorKind::TimedOut.into()),
                _ => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    }

    fn map(file: &std::fs::File) -> std::io::Result<Self> {
        use std::os::fd::AsRawFd;
        // SAFETY: a shared read-write mapping of the whole file, which is at least one Board long;
        // the fd may be closed afterwards (the mapping stays).
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                std::mem::size_of::<Board>(),
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Self { ptr: p as *mut Board })
    }

    fn board(&self) -> &Board {
        // SAFETY: the mapping lives as long as `self`; every field shared between processes is an
        // atomic or a ring slot guarded by the ring's protocol, and zero bytes are a valid Board.
        unsafe { &*self.ptr }
    }

    /// Marks doorbell `who` ready (this process has mapped the board and owns that end).
    fn set_ready(&self, who: usize) {
        let bell = &self.board().bells[who];
        bell.pid.store(std::process::id(), Ordering::Relaxed);
        bell.ready.store(1, Ordering::Release);
    }

    /// Marks doorbell `who` gone (its end is dropped).
    fn clear_ready(&self, who: usize) {
        self.board().bells[who].ready.store(0, Ordering::Release);
    }

    fn is_ready(&self, who: usize) -> bool {
        self.board().bells[who].ready.load(Ordering::Acquire) != 0
    }

    /// Whether doorbell `who` is ready and its owner's process still runs (a system call: for
    /// a second look only).
    fn owner_alive(&self, who: usize) -> bool {
        self.is_ready(who) && ipc::process_alive(self.board().bells[who].pid.load(Ordering::Relaxed))
    }

    /// Wakes process `who` if it sleeps.
    fn ring(&self, who: usize) {
        let bell = &self.board().bells[who];
        bell.rings.fetch_add(1, Ordering::SeqCst);
        if bell.sleeping.load(Ordering::SeqCst) != 0 {
            // SAFETY: FUTEX_WAKE on a u32 in the shared mapping (not PRIVATE: other processes).
            unsafe { libc::syscall(libc::SYS_futex, bell.rings.as_ptr(), libc::FUTEX_WAKE, 1) };
        }
    }

    /// Process `who` sleeps until rung or `timeout` passes, unless `pending()` says a message is
    /// already there.
    fn sleep(&self, who: usize, timeout: Duration, pending: impl Fn() -> bool) -> Wake {
        let bell = &self.board().bells[who];
        let seen = bell.rings.load(Ordering::SeqCst);
        if pending() {
            return Wake::Ready;
        }
        bell.sleeping.store(1, Ordering::SeqCst);
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: FUTEX_WAIT on a u32 in the shared mapping, with a valid relative timeout; it
        // returns at once if the word no longer holds `seen` (a ring since: no lost wake-up).
        let rc = unsafe { libc::syscall(libc::SYS_futex, bell.rings.as_ptr(), libc::FUTEX_WAIT, seen, &ts) };
        bell.sleeping.store(0, Ordering::SeqCst);
        if rc != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EINTR) {
            return ipc::interrupted();
        }
        Wake::Ready
    }
}

impl Drop for Mapped {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `map`, of that length, no longer used.
        unsafe { libc::munmap(self.ptr as *mut libc::c_void, std::mem::size_of::<Board>()) };
    }
}

/// The launcher's end: ticks out, frames in.
pub struct FutexLink {
    map: Mapped,
}

impl FutexLink {
    pub fn create(domain: &Domain) -> std::io::Result<Self> {
        let map = Mapped::create(domain)?;
        map.set_ready(LAUNCH);
        Ok(Self { map })
    }

    /// Whether the plant and agents 1..=`robots` have mapped the board.
    pub fn connected(&self, robots: usize) -> bool {
        (1..2 + robots).all(|who| self.map.is_ready(who))
    }

    pub fn send_tick(&self, t: Tick) -> bool {
        let sent = self.map.board().ticks.push(t);
        self.map.ring(PLANT);
        sent
    }

    /// The frame of tick `k` with when it was taken in, waiting up to `limit`; `None` on timeout.
    pub fn await_frame(&self, k: u64, limit: Duration) -> Result<Option<(Frame, u64)>, Wake> {
        let until = Instant::now() + limit;
        loop {
            while let Some(f) = self.map.board().frames.pop() {
                if f.tick == k {
                    return Ok(Some((f, monotonic_ns())));
                }
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            if self.map.sleep(LAUNCH, left, || !self.map.board().frames.is_empty()) == Wake::Terminate {
                return Err(Wake::Terminate);
            }
        }
    }
}

mod buses;
pub use buses::{FutexAgentBus, FutexPlantBus};
