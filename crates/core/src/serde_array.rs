//! Fixed-size arrays `[T; N]` of any const `N` as serde sequences (feature `serde`).
//!
//! serde itself implements arrays only up to 32 and not for a generic `N`; the
//! `serde-big-array` crate does, but reads the first `N` elements of a longer sequence
//! and drops the rest (a 3-joint configuration read as a 2-joint one without a word).
//! This one refuses a sequence of any other length, naming the expected length.
//! Used as `#[serde(with = "crate::serde_array")]`.

use core::fmt;
use core::marker::PhantomData;

use serde::de::{Error as _, IgnoredAny, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Writes the array as a sequence of `N` elements.
pub fn serialize<S: Serializer, T: Serialize, const N: usize>(
    array: &[T; N],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    let mut tuple = serializer.serialize_tuple(N)?;
    for x in array {
        tuple.serialize_element(x)?;
    }
    tuple.end()
}

/// Reads a sequence of exactly `N` elements.
pub fn deserialize<'de, D: Deserializer<'de>, T: Deserialize<'de> + Copy, const N: usize>(
    deserializer: D,
) -> Result<[T; N], D::Error> {
    deserializer.deserialize_tuple(N, ArrayVisitor::<T, N>(PhantomData))
}

struct ArrayVisitor<T, const N: usize>(PhantomData<T>);

impl<'de, T: Deserialize<'de> + Copy, const N: usize> Visitor<'de> for ArrayVisitor<T, N> {
    type Value = [T; N];

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "an array of {N} elements (one per joint)")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let mut slots: [Option<T>; N] = [None; N];
        for (i, slot) in slots.iter_mut().enumerate() {
            *slot = Some(
                seq.next_element()?
                    .ok_or_else(|| A::Error::invalid_length(i, &self))?,
            );
        }
        let mut extra = 0;
        while seq.next_element::<IgnoredAny>()?.is_some() {
            extra += 1;
        }
        if extra > 0 {
            return Err(A::Error::invalid_length(N + extra, &self));
        }
        // every slot is filled; an empty array (N = 0) has no joint to configure
        match slots.first().copied().flatten() {
            Some(first) => Ok(slots.map(|x| x.unwrap_or(first))),
            None => Err(A::Error::invalid_length(0, &self)),
        }
    }
}
