//! serde for `[T; N]` with a const generic `N` (serde derives only up to 32 and not generically).

use serde::de::{Error, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

pub fn serialize<S: Serializer, T: Serialize, const N: usize>(
    a: &[T; N],
    s: S,
) -> Result<S::Ok, S::Error> {
    let mut t = s.serialize_tuple(N)?;
    for x in a {
        t.serialize_element(x)?;
    }
    t.end()
}

pub fn deserialize<'de, D: Deserializer<'de>, T: Deserialize<'de> + Copy, const N: usize>(
    d: D,
) -> Result<[T; N], D::Error> {
    struct V<T, const N: usize>(core::marker::PhantomData<T>);
    impl<'de, T: Deserialize<'de> + Copy, const N: usize> Visitor<'de> for V<T, N> {
        type Value = [T; N];
        fn expecting(&self, f: &mut core::fmt::Formatter) -> core::fmt::Result {
            write!(f, "an array of length {N}")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
            let mut out: [Option<T>; N] = [None; N];
            for (i, slot) in out.iter_mut().enumerate() {
                *slot = Some(
                    seq.next_element()?
                        .ok_or_else(|| A::Error::invalid_length(i, &self))?,
                );
            }
            if seq.next_element::<T>()?.is_some() {
                return Err(A::Error::invalid_length(N + 1, &self));
            }
            let mut arr = [out[0].ok_or_else(|| A::Error::invalid_length(0, &self))?; N];
            for (a, o) in arr.iter_mut().zip(out.iter()) {
                *a = o.ok_or_else(|| A::Error::invalid_length(0, &self))?;
            }
            Ok(arr)
        }
    }
    if N == 0 {
        return Err(D::Error::custom(
            "an SmQT model needs at least two quadrotors",
        ));
    }
    d.deserialize_tuple(N, V::<T, N>(core::marker::PhantomData))
}
