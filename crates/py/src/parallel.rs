//! Persistent helper threads for `Arm`'s batched calls: the calling thread works through
//! the rows itself and offers the same work to one helper per further core; a helper that
//! has not started by the time the caller runs out of rows is told not to.
//!
//! A thread spawned per call (`std::thread::scope`) costs 20-50 µs to start and join, and on
//! a loaded machine the caller then waits for a thread that has not been scheduled yet;
//! here an idle helper sleeps on a condition variable (waking it is one futex call), rows
//! are claimed in small chunks from one atomic counter (whoever runs takes the next chunk),
//! and the caller only ever waits for a helper that is running a chunk.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, OnceLock};

/// Rows claimed at a time from the shared counter. `Arm`'s rows are groups of 4 states
/// (about 0.3 µs each on the 2-core host): 8 of them are 32 states, so a 1,000-state call
/// is 32 chunks, and the last one leaves the other thread idle for about 2 µs at most.
const CHUNK: usize = 8;

/// The work a caller offers: run chunks until none is left.
type Work<'a> = dyn Fn() + Sync + 'a;

/// A pointer to a caller's [`Work`], its lifetime erased. Only dereferenced by a helper
/// between taking the offer (`Offered` -> `Running`, under the slot's lock) and handing it
/// back (`Running` -> `Idle`); the caller withdraws an offer not taken, and otherwise
/// waits for `Idle`, before its `Work` goes out of scope.
#[derive(Clone, Copy)]
struct WorkPtr(*const Work<'static>);

impl PartialEq for WorkPtr {
    fn eq(&self, other: &Self) -> bool {
        std::ptr::addr_eq(self.0, other.0)
    }
}

// SAFETY: the pointee is `Sync` and outlives every use (see `WorkPtr`).
unsafe impl Send for WorkPtr {}

#[derive(PartialEq)]
enum State {
    Idle,
    Offered(WorkPtr),
    Running(WorkPtr),
}

/// One helper thread's mailbox.
struct Slot {
    state: Mutex<State>,
    /// The helper waits here for an offer.
    offer: Condvar,
    /// A caller waits here for its offer to be handed back.
    done: Condvar,
}

impl Slot {
    fn lock(&self) -> MutexGuard<'_, State> {
        // The lock is never held while user code runs, so it is never poisoned in
        // practice; if it were, the state is still consistent.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The helper's loop: take an offer, run it, hand it back.
    fn serve(&self) {
        let mut g = self.lock();
        loop {
            if let State::Offered(w) = *g {
                *g = State::Running(w);
                drop(g);
                // SAFETY: `w` is alive until this slot is `Idle` again (see `WorkPtr`).
                // It catches its own panics (see `for_rows`).
                unsafe { (*w.0)() };
                g = self.lock();
                *g = State::Idle;
                self.done.notify_all();
            } else {
                g = self.offer.wait(g).unwrap_or_else(|e| e.into_inner());
            }
        }
    }
}

/// The helpers of this process (one per core beyond the first; fewer if a thread cannot
/// be spawned), started on first use.
struct Pool {
    pid: u32,
    slots: Vec<Arc<Slot>>,
}

fn pool() -> Arc<Pool> {
    static POOL: OnceLock<Mutex<Option<Arc<Pool>>>> = OnceLock::new();
    let mut p = POOL
        .get_or_init(|| Mutex::new(None))
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let pid = std::process::id();
    // A forked child has none of its parent's threads: it starts its own.
    if let Some(existing) = p.as_ref().filter(|p| p.pid == pid) {
        return existing.clone();
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let slots = (1..cores)
        .filter_map(|k| {
            let slot = Arc::new(Slot {
                state: Mutex::new(State::Idle),
                offer: Condvar::new(),
                done: Condvar::new(),
            });
            let s = slot.clone();
            std::thread::Builder::new()
                .name(format!("softtouch-arm-{k}"))
                .spawn(move || s.serve())
                .ok()
                .map(|_| slot)
        })
        .collect();
    let new = Arc::new(Pool { pid, slots });
    *p = Some(new.clone());
    new
}

/// `f(i)` for every `i < rows`, each exactly once: by the calling thread alone below
/// `min_rows`, else shared with the idle helpers (one per further core) in chunks of
/// [`CHUNK`] rows. Returns when every row is done; panics if `f` panicked (on any thread).
pub fn for_rows(rows: usize, min_rows: usize, f: &(dyn Fn(usize) + Sync)) {
    if rows < min_rows.max(2 * CHUNK) {
        (0..rows).for_each(f);
        return;
    }
    let chunks = rows.div_ceil(CHUNK);
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let work = || {
        let run = || loop {
            let c = next.fetch_add(1, Ordering::Relaxed);
            if c >= chunks {
                break;
            }
            (c * CHUNK..((c + 1) * CHUNK).min(rows)).for_each(f);
        };
        if catch_unwind(AssertUnwindSafe(run)).is_err() {
            failed.store(true, Ordering::Relaxed);
            // The rows left are not done: make the others stop too.
            next.store(chunks, Ordering::Relaxed);
        }
    };
    let work_ref: &Work<'_> = &work;
    // SAFETY: only the lifetime is erased; see `WorkPtr` for why every use is in it.
    let ptr = WorkPtr(unsafe {
        std::mem::transmute::<*const Work<'_>, *const Work<'static>>(work_ref as *const _)
    });
    let pool = pool();
    // Offer the work to every idle helper (a helper busy with another caller's batch is
    // left alone), then work through the rows here.
    let offered: Vec<&Arc<Slot>> = pool
        .slots
        .iter()
        .take(chunks - 1)
        .filter(|s| {
            let mut g = s.lock();
            if *g == State::Idle {
                *g = State::Offered(ptr);
                s.offer.notify_one();
                true
            } else {
                false
            }
        })
        .collect();
    work();
    for s in offered {
        let mut g = s.lock();
        loop {
            match *g {
                // Not taken: withdrawn (no row is left to do).
                State::Offered(w) if w == ptr => {
                    *g = State::Idle;
                    break;
                }
                State::Running(w) if w == ptr => {
                    g = s.done.wait(g).unwrap_or_else(|e| e.into_inner());
                }
                // Handed back (the slot may already hold another caller's offer).
                _ => break,
            }
        }
    }
    if failed.load(Ordering::Relaxed) {
        panic!("a batched Arm call panicked");
    }
}
