//! Which numbers of quadrotors exist, and the one place where a run-time count `n` becomes the
//! const generic `N` of `smqt-core`'s types.
//!
//! Every front end (scenario validation, the runner, the CLI's `design`, the Python bindings)
//! dispatches through [`with_quad_count!`] (and the enums built on [`for_each_quad_count!`]), so
//! that adding a size is one edit here. Supported: every N in [`MIN_QUADS`]`..=`[`MAX_QUADS`]
//! (N = 2 is the under-actuated S2QT, N ≥ 3 the fully actuated tool when the attachments are not
//! collinear).

/// The fewest quadrotors a tool can have (S2QT).
pub const MIN_QUADS: usize = 2;
/// The most quadrotors a tool can have.
pub const MAX_QUADS: usize = 8;
/// Every supported number of quadrotors, ascending.
pub const QUAD_COUNTS: [usize; MAX_QUADS - MIN_QUADS + 1] = [2, 3, 4, 5, 6, 7, 8];

/// True when `n` quadrotors are supported.
pub const fn is_supported(n: usize) -> bool {
    n >= MIN_QUADS && n <= MAX_QUADS
}

/// The message for an unsupported count (names no field: the caller adds the path).
pub fn unsupported_message(n: usize) -> String {
    format!("{n} quadrotors are not supported (from {MIN_QUADS} to {MAX_QUADS})")
}

/// Calls `$callback!` with the list of supported sizes as `count Variant` pairs, so that an enum
/// over the sizes or a `match` can be generated from the one list:
///
/// ```
/// macro_rules! count_variants {
///     ($($n:literal $v:ident),*) => { [$($n),*].len() };
/// }
/// assert_eq!(smqt_sim::for_each_quad_count!(count_variants), smqt_sim::sizes::QUAD_COUNTS.len());
/// ```
#[macro_export]
macro_rules! for_each_quad_count {
    ($callback:ident) => {
        $callback!(2 N2, 3 N3, 4 N4, 5 N5, 6 N6, 7 N7, 8 N8)
    };
}

/// Runs `$body` with the const `$N` equal to the run-time count `$n`, or evaluates `$other` when
/// `$n` is not a supported size:
///
/// ```
/// fn zeros<const N: usize>() -> usize { [0u8; N].len() }
/// let n = 5;
/// let len = smqt_sim::with_quad_count!(n, N => zeros::<N>(), else 0);
/// assert_eq!(len, 5);
/// assert_eq!(smqt_sim::with_quad_count!(9, N => zeros::<N>(), else 0), 0);
/// ```
#[macro_export]
macro_rules! with_quad_count {
    ($n:expr, $N:ident => $body:expr, else $other:expr) => {
        match $n {
            2 => {
                const $N: usize = 2;
                $body
            }
            3 => {
                const $N: usize = 3;
                $body
            }
            4 => {
                const $N: usize = 4;
                $body
            }
            5 => {
                const $N: usize = 5;
                $body
            }
            6 => {
                const $N: usize = 6;
                $body
            }
            7 => {
                const $N: usize = 7;
                $body
            }
            8 => {
                const $N: usize = 8;
                $body
            }
            _ => $other,
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn len<const N: usize>() -> usize {
        N
    }

    #[test]
    fn dispatch_covers_exactly_the_supported_counts() {
        for n in 0..=MAX_QUADS + 2 {
            let got = with_quad_count!(n, N => Some(len::<N>()), else None);
            assert_eq!(got.is_some(), is_supported(n), "n = {n}");
            if let Some(g) = got {
                assert_eq!(g, n);
            }
        }
        let listed: Vec<usize> = (0..=MAX_QUADS + 2).filter(|&n| is_supported(n)).collect();
        assert_eq!(listed, QUAD_COUNTS.to_vec());
    }
}
