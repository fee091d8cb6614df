//! A min-priority queue on a `u64` key (then a tie-break value), for the decimator's collapses.
//!
//! A *radix heap* (Ahuja, Mehlhorn, Orlin and Tarjan, 1990): items are kept in buckets by the
//! highest bit in which their key differs from the last key popped, so a push is an append and a
//! pop only sorts out the lowest non-empty bucket, whose items then move to lower buckets. Each
//! item moves at most 64 times and usually once or twice, against a binary heap's ~log₂ n
//! unpredictable comparisons per pop, which were a third of decimation's time.
//!
//! A radix heap needs keys no smaller than the last one popped. The decimator's are almost
//! always so (a collapse raises the costs around it), but not always, so a key below the last
//! one goes to a small binary heap of its own, which is popped first: its keys are below
//! everything in the buckets. Items whose key equals the last one popped wait in a binary heap
//! ordered by their tie-break value. So [`RadixHeap::pop`] returns exactly what a binary min-heap
//! of `(key, value)` would, whatever the order of the pushes: the decimator's result does not
//! change (a test compares the two on random sequences).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// A min-queue of `(key, value)` pairs, popped in `(key, value)` order.
#[derive(Clone, Debug)]
pub struct RadixHeap<T: Ord> {
    /// The last key popped from the buckets (0 at first).
    last: u64,
    /// Items keyed `last`, by value.
    equal: BinaryHeap<Reverse<T>>,
    /// `buckets[i]`: items whose key differs from `last` first in bit `i` (from the top).
    buckets: [Vec<(u64, T)>; 64],
    /// Bit i set: `buckets[i]` is not empty.
    filled: u64,
    /// Items keyed below `last`.
    below: BinaryHeap<Reverse<(u64, T)>>,
    len: usize,
}

impl<T: Ord> Default for RadixHeap<T> {
    fn default() -> Self {
        RadixHeap {
            last: 0,
            equal: BinaryHeap::new(),
            buckets: std::array::from_fn(|_| Vec::new()),
            filled: 0,
            below: BinaryHeap::new(),
            len: 0,
        }
    }
}

impl<T: Ord> RadixHeap<T> {
    /// An empty heap.
    pub fn new() -> Self {
        Self::default()
    }

    /// Entries held, stale ones included until they are dropped.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no entry is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Empties the queue and forgets the last key (the buckets keep their memory).
    pub fn clear(&mut self) {
        self.last = 0;
        self.equal.clear();
        for b in &mut self.buckets {
            b.clear();
        }
        self.filled = 0;
        self.below.clear();
        self.len = 0;
    }

    /// Adds `value` at `key`, which must not be below the last key popped (a radix heap is
    /// monotone).
    pub fn push(&mut self, key: u64, value: T) {
        self.len += 1;
        self.place(key, value);
    }

    fn place(&mut self, key: u64, value: T) {
        if key == self.last {
            self.equal.push(Reverse(value));
        } else if key > self.last {
            let i = 63 - (key ^ self.last).leading_zeros() as usize;
            self.buckets[i].push((key, value));
            self.filled |= 1 << i;
        } else {
            self.below.push(Reverse((key, value)));
        }
    }

    /// The smallest `(key, value)`.
    pub fn pop(&mut self) -> Option<(u64, T)> {
        self.pop_live(|_| true)
    }

    /// The smallest `(key, value)` among the items `live` holds for, dropping the others it
    /// meets on the way. For items that, once dead, stay dead (the decimator's stale entries),
    /// this pops what [`RadixHeap::pop`] would once the dead ones were skipped, and dead items
    /// are dropped when their bucket is sorted out instead of being moved down.
    pub fn pop_live(&mut self, mut live: impl FnMut(&T) -> bool) -> Option<(u64, T)> {
        loop {
            if let Some(Reverse((k, v))) = self.below.pop() {
                self.len -= 1;
                if live(&v) {
                    return Some((k, v));
                }
                continue;
            }
            if self.equal.is_empty() {
                if self.filled == 0 {
                    return None;
                }
                // The lowest non-empty bucket holds the smallest keys; its least live one
                // becomes `last`, and its live items all land in lower buckets (or `equal`)
                // relative to it.
                let i = self.filled.trailing_zeros() as usize;
                let mut items = std::mem::take(&mut self.buckets[i]);
                self.filled &= !(1 << i);
                let before = items.len();
                items.retain(|(_, v)| live(v));
                self.len -= before - items.len();
                let Some(least) = items.iter().map(|&(k, _)| k).min() else {
                    self.buckets[i] = items;
                    continue;
                };
                self.last = least;
                for (k, v) in items.drain(..) {
                    self.place(k, v);
                }
                // Give the (now empty) allocation back to its bucket for the next items.
                self.buckets[i] = items;
            }
            let Reverse(value) = self.equal.pop()?;
            self.len -= 1;
            if live(&value) {
                return Some((self.last, value));
            }
        }
    }

    /// Keeps only the items for which `keep(key, value)` holds.
    pub fn retain(&mut self, mut keep: impl FnMut(u64, &T) -> bool) {
        let last = self.last;
        self.equal.retain(|Reverse(v)| keep(last, v));
        self.below.retain(|Reverse((k, v))| keep(*k, v));
        let mut len = self.equal.len() + self.below.len();
        for (i, b) in self.buckets.iter_mut().enumerate() {
            b.retain(|(k, v)| keep(*k, v));
            len += b.len();
            if b.is_empty() {
                self.filled &= !(1 << i);
            }
        }
        self.len = len;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A xorshift64 generator: reproducible test sequences without a dependency.
    fn xorshift(mut x: u64) -> impl FnMut() -> u64 {
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        }
    }

    /// Random pushes and pops, with keys drawn near and below the last one popped, many equal
    /// keys and ties broken by the value, and sweeps by `retain`: every pop is the binary
    /// min-heap's.
    #[test]
    fn pops_what_a_binary_heap_pops() {
        let mut rnd = xorshift(0x9E37_79B9_7F4A_7C15u64);
        for round in 0..40 {
            let mut radix = RadixHeap::new();
            let mut plain: BinaryHeap<Reverse<(u64, u32)>> = BinaryHeap::new();
            let mut last = 0u64;
            let spread = [4u64, 1 << 20, u64::MAX][round % 3];
            for step in 0..4000 {
                match rnd() % 10 {
                    0..=5 => {
                        // Mostly at or above the last key popped, sometimes below it.
                        let r = rnd();
                        let key = match r % 8 {
                            0 => last.saturating_sub(r % 5),
                            1 => last,
                            _ => last.saturating_add(r % spread.max(1)),
                        };
                        let value = (rnd() % 16) as u32;
                        radix.push(key, value);
                        plain.push(Reverse((key, value)));
                    }
                    6..=8 => {
                        let got = radix.pop();
                        assert_eq!(got, plain.pop().map(|Reverse(p)| p), "round {round}, step {step}");
                        if let Some((k, _)) = got {
                            last = k;
                        }
                    }
                    _ => {
                        let odd = rnd() % 2;
                        radix.retain(|k, v| (k ^ *v as u64) % 2 != odd || *v % 3 == 0);
                        plain.retain(|Reverse((k, v))| (k ^ *v as u64) % 2 != odd || *v % 3 == 0);
                    }
                }
                assert_eq!(radix.len(), plain.len());
            }
            while let Some(p) = plain.pop() {
                assert_eq!(radix.pop(), Some(p.0));
            }
            assert!(radix.pop().is_none() && radix.is_empty());
            radix.clear();
            assert!(radix.pop().is_none());
        }
    }

    /// `pop_live` with values that die for good once a threshold passes them (as the
    /// decimator's stale entries do) pops what `pop` and skipping the dead would.
    #[test]
    fn pop_live_skips_what_pop_would_skip() {
        let mut rnd = xorshift(0x2545_F491_4F6C_DD1Du64);
        let (mut fast, mut slow) = (RadixHeap::new(), RadixHeap::new());
        let mut dead_below = 0u32;
        let mut last = 0u64;
        for _ in 0..20000 {
            if !rnd().is_multiple_of(3) {
                let key = last + rnd() % 1000;
                let v = (rnd() % 100_000) as u32;
                fast.push(key, v);
                slow.push(key, v);
            } else {
                dead_below += (rnd() % 8) as u32;
                let live = |v: &u32| *v >= dead_below;
                let got = fast.pop_live(live);
                let want = loop {
                    match slow.pop() {
                        Some((_, v)) if !live(&v) => {}
                        other => break other,
                    }
                };
                assert_eq!(got, want);
                if let Some((k, _)) = got {
                    last = k;
                }
            }
        }
    }
}
