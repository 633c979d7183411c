//! A Rust object shared by Python threads: one call at a time, waited for without the GIL.

use pyo3::prelude::*;
use std::ops::{Deref, DerefMut};
use std::sync::{Mutex, MutexGuard, TryLockError};
use std::thread::ThreadId;
use std::time::Duration;

/// `T` behind a lock that Python threads take in turn. A thread that waits releases the GIL,
/// so the thread holding the lock can finish even where it needs the GIL. A thread that asks
/// again for what it holds (a callback of `InteractiveSession.run` reading the session) gets
/// [`Reentered`] instead of waiting for itself.
pub struct Shared<T> {
    value: Mutex<T>,
    owner: Mutex<Option<ThreadId>>,
}

/// The lock of a [`Shared`], held by this thread.
pub struct Held<'a, T> {
    guard: MutexGuard<'a, T>,
    owner: &'a Mutex<Option<ThreadId>>,
}

/// Why [`Shared::lock`] gave up.
#[derive(Debug)]
pub enum Wait {
    /// The calling thread holds the lock already (further up its own stack).
    Reentered,
    /// A signal handler raised while waiting (Ctrl-C's `KeyboardInterrupt`).
    Interrupted(PyErr),
}

/// How long a waiting thread first sleeps (without the GIL) between attempts; it doubles up to
/// [`LONGEST_WAIT`].
const FIRST_WAIT: Duration = Duration::from_micros(50);

/// The longest sleep between attempts: a waiting thread takes the lock at most this late.
const LONGEST_WAIT: Duration = Duration::from_millis(2);

fn owner_of(owner: &Mutex<Option<ThreadId>>) -> MutexGuard<'_, Option<ThreadId>> {
    owner.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl<T> Shared<T> {
    pub fn new(value: T) -> Self {
        Self { value: Mutex::new(value), owner: Mutex::new(None) }
    }

    /// The value, once no other thread holds it. Python's signal handlers run while waiting,
    /// so Ctrl-C interrupts a thread that waits for a long `run()`. A panic in an earlier call
    /// (raised in Python as `PanicException`) left the value as the core leaves it on an
    /// error, so a poisoned lock is taken over.
    pub fn lock(&self, py: Python<'_>) -> Result<Held<'_, T>, Wait> {
        let me = std::thread::current().id();
        let mut wait = FIRST_WAIT;
        loop {
            let guard = match self.value.try_lock() {
                Ok(guard) => guard,
                Err(TryLockError::Poisoned(poisoned)) => poisoned.into_inner(),
                Err(TryLockError::WouldBlock) => {
                    if *owner_of(&self.owner) == Some(me) {
                        return Err(Wait::Reentered);
                    }
                    py.check_signals().map_err(Wait::Interrupted)?;
                    py.detach(|| std::thread::sleep(wait));
                    wait = (wait * 2).min(LONGEST_WAIT);
                    continue;
                }
            };
            *owner_of(&self.owner) = Some(me);
            return Ok(Held { guard, owner: &self.owner });
        }
    }
}

impl<T> Drop for Held<'_, T> {
    fn drop(&mut self) {
        *owner_of(self.owner) = None;
    }
}

impl<T> Deref for Held<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.guard
    }
}

impl<T> DerefMut for Held<'_, T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.guard
    }
}
