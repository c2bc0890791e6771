//! Which numbers of quadrotors exist, and the one place where a run-time count `n` becomes the
//! const generic `N` of `smqt-core`'s types.
//!
//! Every front end (scenario validation, the runner, the CLI's `design`, the Python bindings)
//! dispatches through [`with_quad_count!`] (and the enums built on [`for_each_quad_count!`]), so
//! that adding a size is one edit here. Supported: every N in [`MIN_QUADS`]`..=`[`MAX_QUADS`]
//! (N = 2 is the under-actuated S2QT, N ≥ 3 the fully actuated tool when the attachments are not
//! collinear).

use smqt_core::SmqtModel;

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
///
/// The second form, `for_each_quad_count!(@with [path::to::macro] args…)`, calls
/// `path::to::macro!(args… ; 2 N2, 3 N3, …)`: the other macros of this module are built on it.
/// **This is the one list of sizes**: adding a size is one edit here (and in [`QUAD_COUNTS`]).
#[macro_export]
macro_rules! for_each_quad_count {
    ($callback:ident) => {
        $callback! { 2 N2, 3 N3, 4 N4, 5 N5, 6 N6, 7 N7, 8 N8 }
    };
    (@with [$($callback:tt)*] $($args:tt)*) => {
        $($callback)*! { $($args)* ; 2 N2, 3 N3, 4 N4, 5 N5, 6 N6, 7 N7, 8 N8 }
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
        $crate::for_each_quad_count!(@with [$crate::__with_quad_count] ($n) $N { $body } { $other })
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __with_quad_count {
    (($n:expr) $N:ident $body:block $other:block ; $($k:literal $v:ident),*) => {
        match $n {
            $(
                $k => {
                    const $N: usize = $k;
                    $body
                }
            )*
            _ => $other,
        }
    };
}

/// Defines an enum with one variant per supported size, `N2(T<2>)` … `N8(T<8>)`, where `T` is a
/// type (alias) with one const parameter, plus `From<T<N>>` for every size and
/// `quad_count(&self) -> usize`. Match it with [`dispatch_sized!`].
///
/// ```
/// type Thrusts<const N: usize> = [f64; N];
/// smqt_sim::sized_enum! {
///     /// Hover thrusts of any size (N).
///     #[derive(Debug)]
///     pub enum AnyThrusts(Thrusts)
/// }
/// let t = AnyThrusts::from([1.0; 7]);
/// assert_eq!(t.quad_count(), 7);
/// assert_eq!(smqt_sim::dispatch_sized!(&t, AnyThrusts, a => a.iter().sum::<f64>()), 7.0);
/// ```
#[macro_export]
macro_rules! sized_enum {
    ($(#[$meta:meta])* $vis:vis enum $name:ident ( $inner:ident )) => {
        $crate::for_each_quad_count!(@with [$crate::__sized_enum] ($(#[$meta])*) $vis $name $inner);
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __sized_enum {
    (($(#[$meta:meta])*) $vis:vis $name:ident $inner:ident ; $($k:literal $v:ident),*) => {
        $(#[$meta])*
        $vis enum $name {
            $(
                #[doc = concat!(stringify!($k), " quadrotors.")]
                $v($inner<$k>),
            )*
        }

        $(
            impl From<$inner<$k>> for $name {
                fn from(x: $inner<$k>) -> Self {
                    Self::$v(x)
                }
            }
        )*

        impl $name {
            /// The number of quadrotors N of the variant.
            #[allow(dead_code)]
            pub const fn quad_count(&self) -> usize {
                match self {
                    $(Self::$v(_) => $k,)*
                }
            }
        }
    };
}

/// Evaluates `$body` with `$x` bound to the value inside any variant of an enum defined by
/// [`sized_enum!`] (`$value` by value, `&` or `&mut`, as a `match` would bind it); `$enum` is the
/// enum's type. The body is compiled once per size, so it may call const-generic code.
#[macro_export]
macro_rules! dispatch_sized {
    ($value:expr, $enum:ty, $x:ident => $body:expr) => {
        $crate::for_each_quad_count!(@with [$crate::__dispatch_sized] ($value) ($enum) $x { $body })
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __dispatch_sized {
    (($value:expr) ($enum:ty) $x:ident $body:block ; $($k:literal $v:ident),*) => {{
        #[allow(unused_qualifications)]
        type __SizedEnum = $enum;
        match $value {
            $(__SizedEnum::$v($x) => $body,)*
        }
    }};
}

/// `Box<SmqtModel<N>>`: the payload of [`AnyModel`].
pub type ModelBox<const N: usize> = Box<SmqtModel<N>>;

sized_enum! {
    /// A validated model of any supported size (the one run-time model type of every front end:
    /// the CLI's `design`, the Python `Model`). Build one with
    /// `AnyModel::from(Box::new(model))` or `AnyModel::from_spec` (a scenario's `[model]`,
    /// `crate::scenario`); use it with [`with_model!`].
    #[derive(Clone, Debug, PartialEq)]
    pub enum AnyModel(ModelBox)
}

/// Evaluates `$body` with `$m: &SmqtModel<N>` for the model inside an [`AnyModel`] (given by
/// value or by reference):
///
/// ```
/// use smqt_core::{model::ModelParams, SmqtModel};
/// use smqt_sim::sizes::AnyModel;
/// let m = AnyModel::from(Box::new(SmqtModel::new(ModelParams::<3>::s3qt()).unwrap()));
/// assert_eq!(smqt_sim::with_model!(&m, m => m.thrust_max().len()), 3);
/// ```
#[macro_export]
macro_rules! with_model {
    ($model:expr, $m:ident => $body:expr) => {
        $crate::dispatch_sized!($model, $crate::sizes::AnyModel, __boxed => {
            // `&Box<SmqtModel<N>>` or `Box<SmqtModel<N>>` -> `&SmqtModel<N>`
            let $m = __boxed.as_ref();
            $body
        })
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

    macro_rules! listed_counts {
        ($($n:literal $v:ident),*) => { [$($n),*] };
    }

    /// n quadrotors on a circle of radius 0.5 m in the tool's N-E plane, 0.1 m above its centre
    /// of mass, cones tilted 20° outwards with φ = 60°.
    fn ring(n: usize) -> crate::scenario::ModelSpec {
        use crate::scenario::{AttachmentSpec, InertiaSpec, ModelSpec, RigidBodySpec};
        let attachments = (0..n)
            .map(|i| {
                let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                let t = 20f64.to_radians();
                AttachmentSpec {
                    r: [0.5 * a.cos(), 0.5 * a.sin(), -0.1],
                    p: [t.sin() * a.cos(), t.sin() * a.sin(), -t.cos()],
                    phi_deg: 60.0,
                }
            })
            .collect();
        ModelSpec {
            tool: Some(RigidBodySpec {
                mass: Some(0.5),
                inertia: Some(InertiaSpec::Diagonal([0.02, 0.02, 0.04])),
            }),
            attachments: Some(attachments),
            ..ModelSpec::default()
        }
    }

    #[test]
    fn the_one_list_drives_every_macro() {
        assert_eq!(for_each_quad_count!(listed_counts), QUAD_COUNTS);
        for n in 0..=MAX_QUADS + 2 {
            match AnyModel::from_spec(&ring(n)) {
                Ok(m) => {
                    assert!(is_supported(n), "n = {n}");
                    assert_eq!(m.quad_count(), n);
                    assert_eq!(with_model!(&m, m => m.thrust_max().len()), n);
                    assert_eq!(with_model!(m.clone(), m => m.params().attachments.len()), n);
                    let b = with_model!(m, m => m.actuation().rank);
                    assert_eq!(b, if n == 2 { 5 } else { 6 }, "n = {n}");
                }
                Err(e) => {
                    assert!(!is_supported(n), "n = {n}: {e}");
                    assert_eq!(e.path, "model.attachments", "n = {n}");
                    assert!(e.message.contains("not supported"), "{e}");
                }
            }
        }
    }
}
