//! Fixed-length arrays in settings files, read strictly: serde's `[T; N]` takes the
//! first N elements of a longer array without a word (`efd_limits = [-5, 5, 7]` was
//! read as [−5, 5]); these helpers refuse any other length, naming the expected count.
//! Use with `#[serde(deserialize_with = "…")]`.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

fn array<'de, D: Deserializer<'de>, T, const N: usize>(v: Vec<T>) -> Result<[T; N], D::Error> {
    let len = v.len();
    v.try_into()
        .map_err(|_| D::Error::invalid_length(len, &format!("exactly {N} values").as_str()))
}

/// Exactly N values.
pub fn exactly<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    array::<D, T, N>(Vec::deserialize(d)?)
}

/// An optional array of exactly N values (use with `#[serde(default)]`).
pub fn exactly_opt<'de, D, T, const N: usize>(d: D) -> Result<Option<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Option::<Vec<T>>::deserialize(d)?
        .map(array::<D, T, N>)
        .transpose()
}

/// A list of arrays of exactly N values each.
pub fn each_exactly<'de, D, T, const N: usize>(d: D) -> Result<Vec<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Vec::<Vec<T>>::deserialize(d)?
        .into_iter()
        .map(array::<D, T, N>)
        .collect()
}
