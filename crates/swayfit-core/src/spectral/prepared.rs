//! What a thread keeps of the preparations that depend only on their
//! inputs (the expected-measures engine, the debiased likelihood's kernel
//! rows): a batch fits trial after trial of one length and protocol, and
//! each would otherwise prepare the same thing again.

use std::cell::RefCell;
use std::thread::LocalKey;

/// Preparations a thread keeps of one kind (a batch's trial lengths, a
/// session's bodies); the oldest goes first.
pub const KEPT_PER_THREAD: usize = 4;

/// A thread's kept preparations of one kind, by key.
pub type Kept<T> = RefCell<Vec<(String, T)>>;

/// The preparation of `key` from `kept`, else `make`'s (kept for the next
/// time). `key` must spell every input `make` reads: `Debug` spells each
/// f64 in its shortest form that reads back to it, so equal keys are equal
/// inputs and the kept value is the value `make` would give, to the bit.
pub fn kept_or_made<T: Clone, E>(
    kept: &'static LocalKey<Kept<T>>,
    key: String,
    make: impl FnOnce() -> Result<T, E>,
) -> Result<T, E> {
    let found = kept.with(|k| {
        k.borrow()
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v.clone())
    });
    if let Some(v) = found {
        return Ok(v);
    }
    let made = make()?;
    kept.with(|k| {
        let mut k = k.borrow_mut();
        if k.len() == KEPT_PER_THREAD {
            k.remove(0);
        }
        k.push((key, made.clone()));
    });
    Ok(made)
}

#[cfg(test)]
mod tests {
    use super::*;

    thread_local! {
        static SQUARES: Kept<u64> = const { RefCell::new(Vec::new()) };
    }

    /// A key is made once while kept; the oldest of more than the thread
    /// keeps is made again.
    #[test]
    fn a_kept_value_is_made_once_until_it_is_the_oldest_of_too_many() {
        let made = std::cell::Cell::new(0);
        let square = |n: u64| {
            kept_or_made(&SQUARES, n.to_string(), || {
                made.set(made.get() + 1);
                Ok::<u64, ()>(n * n)
            })
            .unwrap()
        };
        assert_eq!(square(3), 9);
        assert_eq!(square(3), 9);
        assert_eq!(made.get(), 1);
        for n in 4..4 + KEPT_PER_THREAD as u64 {
            square(n);
        }
        assert_eq!(made.get(), 1 + KEPT_PER_THREAD);
        assert_eq!(square(3), 9, "3 was the oldest: made again");
        assert_eq!(made.get(), 2 + KEPT_PER_THREAD);
    }
}
