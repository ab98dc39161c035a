//! A bounded single-producer single-consumer ring of `Copy` messages, usable in memory
//! shared between two processes.
//!
//! ```text
//! head (producer writes)  tail (consumer writes)   slots[N]
//!   u64, own cache line     u64, own cache line      message copies
//! ```
//! `head` and `tail` count messages ever pushed and popped; `head − tail` is the fill.
//! The producer writes the slot, then publishes it with a release store of `head`; the
//! consumer reads `head` with acquire, copies the slot out, then frees it with a release
//! store of `tail`. Neither side ever waits, locks or allocates. All-zero memory is an
//! empty ring, which is how a freshly mapped region starts.
//!
//! The counters live in memory the other process can write, so they are not trusted: a
//! fill above `N`, which no pair of correct ends produces, is a corrupted ring. The
//! consumer then reads nothing (it would read slots nobody published, and a loop that
//! pops until empty would not end) and the producer writes nothing (the ring looks
//! full); [`Ring::is_corrupt`] tells the two apart from an empty or full ring.
//!
//! When the ring is full, [`Ring::try_push`] hands the message back instead of dropping
//! or overwriting anything (no message is ever modified while the other side may read
//! it). The model check lives in `rt-controller/tests/loom_ring.rs`
//! (`RUSTFLAGS="--cfg loom"`).
#![allow(unsafe_code)]

use core::mem::MaybeUninit;

#[cfg(loom)]
use loom::cell::UnsafeCell;
#[cfg(loom)]
use loom::sync::atomic::{AtomicU64, Ordering};

#[cfg(not(loom))]
use core::cell::UnsafeCell;
#[cfg(not(loom))]
use core::sync::atomic::{AtomicU64, Ordering};

#[repr(C, align(64))]
struct CacheLine<T>(T);

#[repr(C)]
struct Slot<T>(UnsafeCell<MaybeUninit<T>>);

impl<T: Copy> Slot<T> {
    /// # Safety
    /// Only the producer may call this, and only for a slot the consumer has freed.
    unsafe fn write(&self, value: T) {
        #[cfg(not(loom))]
        // SAFETY: the caller owns the slot (see the function's contract).
        unsafe {
            (*self.0.get()).write(value);
        }
        #[cfg(loom)]
        self.0.with_mut(|slot| {
            // SAFETY: as above.
            unsafe { (*slot).write(value) };
        });
    }

    /// # Safety
    /// Only the consumer may call this, and only for a slot the producer has published.
    unsafe fn read(&self) -> T {
        #[cfg(not(loom))]
        // SAFETY: the slot was fully written before `head` was released past it.
        unsafe {
            (*self.0.get()).assume_init()
        }
        #[cfg(loom)]
        self.0.with(|slot| {
            // SAFETY: as above.
            unsafe { (*slot).assume_init() }
        })
    }
}

/// A bounded SPSC ring of `N` messages.
#[repr(C)]
pub struct Ring<T: Copy, const N: usize> {
    head: CacheLine<AtomicU64>,
    tail: CacheLine<AtomicU64>,
    slots: [Slot<T>; N],
}

// SAFETY: access to each slot is handed back and forth by the head/tail protocol, so at
// most one side touches a slot at a time; T is Copy (no drop, no interior references).
unsafe impl<T: Copy + Send, const N: usize> Sync for Ring<T, N> {}
// SAFETY: as above.
unsafe impl<T: Copy + Send, const N: usize> Send for Ring<T, N> {}

impl<T: Copy, const N: usize> core::fmt::Debug for Ring<T, N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Ring")
            .field("capacity", &N)
            .field("len", &self.len())
            .finish()
    }
}

impl<T: Copy, const N: usize> Ring<T, N> {
    /// An empty ring (for use in ordinary memory; in shared memory, zeroed bytes are an
    /// empty ring).
    pub fn new() -> Self {
        Self {
            head: CacheLine(AtomicU64::new(0)),
            tail: CacheLine(AtomicU64::new(0)),
            slots: core::array::from_fn(|_| Slot(UnsafeCell::new(MaybeUninit::uninit()))),
        }
    }

    /// Capacity.
    pub const fn capacity(&self) -> usize {
        N
    }

    /// Messages waiting.
    pub fn len(&self) -> usize {
        let head = self.head.0.load(Ordering::Acquire);
        let tail = self.tail.0.load(Ordering::Acquire);
        head.wrapping_sub(tail).min(N as u64) as usize
    }

    /// Whether the counters hold a fill above the capacity, which no correct producer
    /// and consumer produce (the shared memory was written by something else). Such a
    /// ring is never read from or written to.
    ///
    /// Only for the producer or the consumer: one of the two counters is then its own,
    /// and the answer is exact. A third party reads two counters that both move, and may
    /// see a fill above `N` (or below 0) that never was.
    pub fn is_corrupt(&self) -> bool {
        let tail = self.tail.0.load(Ordering::Acquire);
        let head = self.head.0.load(Ordering::Acquire);
        head.wrapping_sub(tail) > N as u64
    }

    /// Whether nothing is waiting.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Producer side: append `value`, or hand it back if the ring is full.
    ///
    /// Must only be called by the one producer.
    pub fn try_push(&self, value: T) -> Result<(), T> {
        let head = self.head.0.load(Ordering::Relaxed);
        let tail = self.tail.0.load(Ordering::Acquire);
        if head.wrapping_sub(tail) >= N as u64 {
            return Err(value);
        }
        let Some(slot) = self.slots.get((head % N as u64) as usize) else {
            return Err(value);
        };
        // SAFETY: the slot at `head` was freed by the consumer (tail > head − N, read with
        // acquire above) and only this producer writes slots.
        unsafe { slot.write(value) };
        self.head.0.store(head.wrapping_add(1), Ordering::Release);
        Ok(())
    }

    /// Consumer side: take the oldest message, if any.
    ///
    /// Must only be called by the one consumer.
    pub fn try_pop(&self) -> Option<T> {
        let tail = self.tail.0.load(Ordering::Relaxed);
        let head = self.head.0.load(Ordering::Acquire);
        // Empty, or corrupted counters (see the module docs): nothing to read.
        if head == tail || head.wrapping_sub(tail) > N as u64 {
            return None;
        }
        let slot = self.slots.get((tail % N as u64) as usize)?;
        // SAFETY: head > tail (acquire), so the producer finished writing this slot and
        // will not touch it again until tail moves past it.
        let value = unsafe { slot.read() };
        self.tail.0.store(tail.wrapping_add(1), Ordering::Release);
        Some(value)
    }

    /// Consumer side: pop everything waiting and return the newest message with the
    /// number of older ones it superseded.
    pub fn pop_newest(&self) -> Option<(T, u64)> {
        let mut newest = self.try_pop()?;
        let mut superseded = 0;
        while let Some(next) = self.try_pop() {
            newest = next;
            superseded += 1;
        }
        Some((newest, superseded))
    }
}

#[cfg(not(loom))]
impl<T: Copy, const N: usize> Default for Ring<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(all(test, not(loom)))]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn fifo_full_and_hand_back() {
        let ring: Ring<u32, 4> = Ring::new();
        for i in 0..4 {
            ring.try_push(i).unwrap();
        }
        assert_eq!(ring.try_push(99), Err(99), "full: the value comes back");
        assert_eq!(ring.len(), 4);
        assert_eq!(ring.try_pop(), Some(0));
        ring.try_push(4).unwrap();
        assert_eq!(ring.pop_newest(), Some((4, 3)));
        assert!(ring.is_empty());
        assert_eq!(ring.try_pop(), None);
    }

    /// Counters no correct pair of ends produces (as from memory another process
    /// overwrote): nothing is read or written, and the ring says it is corrupt.
    #[test]
    fn corrupted_counters_are_neither_read_nor_written() {
        for (head, tail) in [(5u64, 0u64), (u64::MAX / 2, 3), (0, 1), (7, 9)] {
            let ring: Ring<u32, 4> = Ring::new();
            ring.head.0.store(head, Ordering::Relaxed);
            ring.tail.0.store(tail, Ordering::Relaxed);
            assert!(ring.is_corrupt(), "{head} {tail}");
            assert_eq!(ring.try_pop(), None);
            assert_eq!(ring.pop_newest(), None);
            assert_eq!(ring.try_push(1), Err(1));
            assert_eq!(ring.tail.0.load(Ordering::Relaxed), tail, "tail untouched");
            assert_eq!(ring.head.0.load(Ordering::Relaxed), head, "head untouched");
        }
        // A full ring and an empty one are not corrupt, whatever their counts.
        let ring: Ring<u32, 4> = Ring::new();
        ring.head.0.store(u64::MAX, Ordering::Relaxed);
        ring.tail.0.store(u64::MAX - 4, Ordering::Relaxed);
        assert!(!ring.is_corrupt());
        assert_eq!(ring.try_push(1), Err(1));
        ring.tail.0.store(u64::MAX, Ordering::Relaxed);
        assert!(!ring.is_corrupt() && ring.try_pop().is_none());
    }

    #[test]
    fn zeroed_memory_is_an_empty_ring() {
        // SAFETY: atomics, UnsafeCell and MaybeUninit are all valid when zeroed.
        let ring: Ring<[u64; 3], 8> = unsafe { core::mem::zeroed() };
        assert!(ring.is_empty());
        ring.try_push([1, 2, 3]).unwrap();
        assert_eq!(ring.try_pop(), Some([1, 2, 3]));
    }

    #[test]
    fn two_threads_lose_nothing() {
        extern crate std;
        let ring: Ring<u64, 16> = Ring::new();
        const COUNT: u64 = 200_000;
        std::thread::scope(|s| {
            s.spawn(|| {
                let mut next = 0;
                while next < COUNT {
                    if ring.try_push(next).is_ok() {
                        next += 1;
                    } else {
                        core::hint::spin_loop();
                    }
                }
            });
            let mut expected = 0;
            while expected < COUNT {
                if let Some(v) = ring.try_pop() {
                    assert_eq!(v, expected);
                    expected += 1;
                } else {
                    core::hint::spin_loop();
                }
            }
        });
    }
}
