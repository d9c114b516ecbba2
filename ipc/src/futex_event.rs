//! An iceoryx2 event concept whose trigger is a Linux futex word in the listener's own shared
//! memory: a notify is an atomic exchange, plus a `FUTEX_WAKE` system call only when the listener
//! sleeps; a wait is `FUTEX_WAIT_BITSET` with an absolute CLOCK_MONOTONIC deadline (no polling,
//! no file descriptor, no socket).
//!
//! It is built on iceoryx2-cal's generic event ([`EventImpl`]) exactly as the semaphore variant
//! (`iceoryx2_cal::event::SemaphoreShmCountingBitSet`) is: the event state (which ids fired, how
//! often), the notification-state handshake and the storage are iceoryx2's; this module provides
//! only the trigger, a [`HandlerInterface`] ([`FutexNotifier`]) and a [`WaiterInterface`]
//! ([`FutexWaiter`]) over a [`FutexMgmt`] word that lives in the listener's
//! `State<E, FutexMgmt>`. [`FutexShmCountingBitSet`] is the event type a service uses
//! (`type Event = FutexShmCountingBitSet`), the counterpart of `SemaphoreShmCountingBitSet`.
//!
//! # The futex word
//!
//! Two bits, in a `u32` on its own in the listener's storage: `SIGNALED` (a notification not yet
//! taken in) and `SLEEPING` (the listener is in, or about to enter, `FUTEX_WAIT`).
//!
//! * A notifier swaps the word to `SIGNALED`. Only when the old value had `SLEEPING` does it make
//!   the `FUTEX_WAKE` call; the swap cleared `SLEEPING`, so of several notifiers racing only one
//!   makes it. A notify to a listener that is busy costs one atomic instruction.
//! * The listener takes a pending `SIGNALED` without a system call. Otherwise it sets `SLEEPING`
//!   (compare-exchange from the value it saw) and calls `FUTEX_WAIT_BITSET` expecting exactly
//!   `SLEEPING`: a notify between its look and its sleep changed the word, so the kernel returns
//!   at once (`EAGAIN`) and no wake-up is lost.
//! * The deadline is absolute (CLOCK_MONOTONIC, computed once per wait), so a wait that is
//!   interrupted and resumed, by a signal handler or by SIGSTOP/SIGCONT, still ends when it was
//!   meant to, and a deadline that passed while the process was stopped ends it at once.
//!
//! # Guarantees and limits
//!
//! * **EINTR**: a signal handler that runs during the wait does not end it. The wait asks
//!   whether termination was requested ([`crate::termination::termination_requested`], a request kept for
//!   the life of the process); only then does it return
//!   [`ListenerWaitError::InterruptSignal`]. Any other signal (SIGCONT after a pause, which
//!   iceoryx2's handler catches; SIGUSR1; SIGCHLD) is retried toward the same deadline. So an
//!   `InterruptSignal` from this listener *is* the termination request. (As for every blocking
//!   call, only the thread the kernel delivers the signal to is interrupted; in a process whose
//!   one thread waits, that is the waiter.)
//! * **A notifier that dies** holds nothing: there is no lock, only the word. A notifier killed
//!   before its swap delivered nothing; one killed after it delivered its notification. The
//!   listener's wait ends at its deadline as usual, and the storage is removed when the listener
//!   goes (its owner), or by iceoryx2's stale-resource clean-up when the listener's process died.
//! * **One waiter**: a listener is waited on by one thread at a time (iceoryx2's `Listener` port
//!   guarantees it: its thread-safety policy is single-threaded or a mutex around the wait).
//! * **No file descriptor**: like the semaphore variant, such listeners cannot be attached to a
//!   `WaitSet` (iceoryx2 rejects it at compile time: no `SynchronousMultiplexing`).
//! * Linux only (`futex(2)`); the word must be in memory shared by `MAP_SHARED`, which iceoryx2's
//!   POSIX shared-memory storage is, so the operations are not `FUTEX_PRIVATE_FLAG`.

use core::fmt::Debug;
use core::marker::PhantomData;
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::sync::atomic::{AtomicU32, Ordering};
use core::time::Duration;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::dynamic_storage::{DynamicStorage, posix_shared_memory};
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::event_state::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    FileName, ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError, Path,
};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};

/// A notification is pending.
const SIGNALED: u32 = 1;
/// The listener sleeps (or is about to) in `FUTEX_WAIT_BITSET` and must be woken.
const SLEEPING: u32 = 2;

/// The event concept: iceoryx2's counting bit set and notification handshake, woken by a futex.
pub type FutexShmCountingBitSet = GenericFutexTrigger<
    RelocatableCountingBitSet,
    posix_shared_memory::Storage<State<RelocatableCountingBitSet, FutexMgmt>>,
>;

/// The futex trigger over any event state and storage (cf. `GenericSemaphoreTrigger`).
#[allow(type_alias_bounds)] // not enforced, but they state the contract, as iceoryx2-cal's do
pub type GenericFutexTrigger<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>> =
    EventImpl<E, FutexMgmt, Storage, FutexNotifier<E, Storage>, FutexWaiter<E, Storage>>;

/// The futex word of one listener. It lives in the listener's shared memory (the `handle` of its
/// `State`); every process that notifies the listener maps it. All zero is the idle state.
#[derive(Debug, Default)]
#[repr(C)]
pub struct FutexMgmt {
    word: AtomicU32,
}

// SAFETY: the type is a single `u32` (`repr(C)`), with the same layout in every process, no
// pointers and no process-local state; every bit pattern is a valid (at worst spurious) state.
unsafe impl ZeroCopySend for FutexMgmt {}

/// Why a [`FutexMgmt::wait`] ended without a notification and without reaching its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FutexWaitError {
    /// A signal interrupted the wait and the caller's `stop_on_signal` asked to end it.
    Interrupted,
    /// `futex(2)` failed with this errno (not EINTR, EAGAIN or ETIMEDOUT).
    Failed(i32),
}

impl FutexMgmt {
    /// The idle word: nothing pending, nobody sleeping.
    pub const fn new() -> Self {
        Self { word: AtomicU32::new(0) }
    }

    /// Marks a notification pending and wakes the waiter if it sleeps. Returns whether it made
    /// the `FUTEX_WAKE` system call (only when the waiter had announced that it sleeps).
    pub fn notify(&self) -> bool {
        // SeqCst: the event state the notifier activated before is visible to the waiter that
        // sees SIGNALED (and the handshake of `EventImpl` is SeqCst throughout).
        let old = self.word.swap(SIGNALED, Ordering::SeqCst);
        if old & SLEEPING == 0 {
            return false;
        }
        futex_wake(&self.word);
        true
    }

    /// Takes a pending notification without blocking; whether there was one.
    pub fn try_take(&self) -> bool {
        // A plain load first: an idle look costs no read-modify-write.
        self.word.load(Ordering::SeqCst) & SIGNALED != 0 && self.word.swap(0, Ordering::SeqCst) & SIGNALED != 0
    }

    /// Blocks until a notification is pending (then takes it: `Ok(true)`) or CLOCK_MONOTONIC
    /// reaches `deadline` (`Ok(false)`); `None` waits without a deadline. A signal handler that
    /// interrupts the sleep calls `stop_on_signal`: `true` ends the wait with
    /// [`FutexWaitError::Interrupted`], `false` sleeps again toward the same deadline. One waiter
    /// at a time.
    pub fn wait(
        &self,
        deadline: Option<&libc::timespec>,
        mut stop_on_signal: impl FnMut() -> bool,
    ) -> Result<bool, FutexWaitError> {
        loop {
            let seen = self.word.load(Ordering::SeqCst);
            if seen & SIGNALED != 0 {
                self.word.swap(0, Ordering::SeqCst);
                return Ok(true);
            }
            if seen & SLEEPING == 0
                && self.word.compare_exchange(seen, seen | SLEEPING, Ordering::SeqCst, Ordering::SeqCst).is_err()
            {
                continue; // a notifier came in between: look again
            }
            match futex_wait_bitset(&self.word, SLEEPING, deadline) {
                // Woken, or the word changed before we slept (EAGAIN), or a spurious wake: look.
                Ok(()) | Err(libc::EAGAIN) => {}
                Err(libc::EINTR) => {
                    if stop_on_signal() {
                        self.word.fetch_and(!SLEEPING, Ordering::SeqCst);
                        return Err(FutexWaitError::Interrupted);
                    }
                }
                Err(libc::ETIMEDOUT) => {
                    // A notify may have landed after the kernel's timeout: take it, it is ours.
                    let last = self.word.fetch_and(!SLEEPING, Ordering::SeqCst);
                    return Ok(last & SIGNALED != 0 && self.try_take());
                }
                Err(errno) => {
                    self.word.fetch_and(!SLEEPING, Ordering::SeqCst);
                    return Err(FutexWaitError::Failed(errno));
                }
            }
        }
    }
}

/// CLOCK_MONOTONIC `timeout` from now, as the absolute deadline `FUTEX_WAIT_BITSET` takes; `None`
/// when it is beyond what a timespec holds (wait without a deadline).
pub fn deadline_after(timeout: Duration) -> Option<libc::timespec> {
    let mut now = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `now` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now) };
    let nanos = now.tv_nsec as u64 + u64::from(timeout.subsec_nanos());
    let secs = (now.tv_sec as u64).checked_add(timeout.as_secs())?.checked_add(nanos / 1_000_000_000)?;
    Some(libc::timespec {
        tv_sec: libc::time_t::try_from(secs).ok()?,
        tv_nsec: (nanos % 1_000_000_000) as libc::c_long,
    })
}

/// `FUTEX_WAIT_BITSET` on `word` while it holds `expected`, until the absolute CLOCK_MONOTONIC
/// `deadline` (or forever); the errno on failure.
fn futex_wait_bitset(word: &AtomicU32, expected: u32, deadline: Option<&libc::timespec>) -> Result<(), i32> {
    let timeout = deadline.map_or(core::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: `word` is a live, aligned u32 (an atomic borrowed for the call); `timeout` is null or
    // a valid timespec borrowed for the call; uaddr2 is unused by FUTEX_WAIT_BITSET. Without
    // FUTEX_CLOCK_REALTIME the absolute timeout is on CLOCK_MONOTONIC.
    let rc = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT_BITSET,
            expected,
            timeout,
            core::ptr::null::<u32>(),
            libc::FUTEX_BITSET_MATCH_ANY,
        )
    };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error().raw_os_error().unwrap_or(libc::EINVAL)) }
}

/// `FUTEX_WAKE` of one waiter of `word`.
fn futex_wake(word: &AtomicU32) {
    // SAFETY: `word` is a live, aligned u32; FUTEX_WAKE only reads the address as a key. A wake
    // of nobody (the waiter already left) is harmless.
    unsafe { libc::syscall(libc::SYS_futex, word.as_ptr(), libc::FUTEX_WAKE, 1) };
}

/// A [`FutexMgmt`] inside the storage of the `EventImpl` handle or waiter that owns this value.
#[derive(Debug)]
struct SharedWord(NonNull<FutexMgmt>);

impl SharedWord {
    /// # Safety
    ///
    /// `mgmt` must stay valid and in place for the life of the returned value. `EventImpl`
    /// guarantees it for its trigger: the `Handle` and the `Waiter` own the storage the word is
    /// mapped in next to the trigger, and drop the trigger first (field order).
    unsafe fn new(mgmt: &FutexMgmt) -> Self {
        Self(NonNull::from(mgmt))
    }

    fn get(&self) -> &FutexMgmt {
        // SAFETY: the contract of `new`: the word outlives `self`; it is only used through
        // atomics, from any number of processes.
        unsafe { self.0.as_ref() }
    }
}

// SAFETY: the pointee is atomics only, in memory mapped for the pointer's whole life.
unsafe impl Send for SharedWord {}
// SAFETY: as for Send.
unsafe impl Sync for SharedWord {}

/// The notifier's end of the trigger: the listener's word.
#[derive(Debug)]
pub struct FutexNotifier<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>> {
    word: SharedWord,
    _state: PhantomData<(E, Storage)>,
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>> Abandonable for FutexNotifier<E, Storage> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>> HandlerInterface<E, FutexMgmt, Storage>
    for FutexNotifier<E, Storage>
{
    fn open(_name: &FileName, _config: &Configuration, mgmt: &FutexMgmt) -> Result<Self, NotifierOpenError> {
        // SAFETY: `mgmt` is in the storage `EventImpl`'s handle keeps beside this value (see
        // `SharedWord::new`); the storage was opened only once the listener had initialised it.
        Ok(Self { word: unsafe { SharedWord::new(mgmt) }, _state: PhantomData })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        self.word.get().notify();
        Ok(())
    }
}

/// The listener's end of the trigger: the word it created in its storage.
#[derive(Debug)]
pub struct FutexWaiter<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>> {
    word: SharedWord,
    _state: PhantomData<(E, Storage)>,
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>> FutexWaiter<E, Storage> {
    fn wait(&self, deadline: Option<&libc::timespec>) -> Result<(), ListenerWaitError> {
        match self.word.get().wait(deadline, crate::termination::termination_requested) {
            Ok(_) => Ok(()),
            Err(FutexWaitError::Interrupted) => Err(ListenerWaitError::InterruptSignal),
            Err(FutexWaitError::Failed(_)) => Err(ListenerWaitError::InternalFailure),
        }
    }
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>> Abandonable for FutexWaiter<E, Storage> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>> WaiterInterface<E, FutexMgmt, Storage>
    for FutexWaiter<E, Storage>
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(_name: &FileName, _config: &Configuration) -> Result<bool, NamedConceptRemoveError> {
        // The word has no resource of its own: it goes with the storage.
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        let mgmt = mgmt.write(FutexMgmt::new());
        // SAFETY: `mgmt` is in the storage `EventImpl`'s waiter keeps beside this value (see
        // `SharedWord::new`).
        Ok(Self { word: unsafe { SharedWord::new(mgmt) }, _state: PhantomData })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        self.word.get().try_take();
        Ok(())
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        if timeout.is_zero() {
            return self.try_wait();
        }
        match deadline_after(timeout) {
            Some(deadline) => self.wait(Some(&deadline)),
            None => self.wait(None),
        }
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.wait(None)
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        self.word.get().try_take();
        Ok(())
    }
}

#[cfg(test)]
mod tests;
