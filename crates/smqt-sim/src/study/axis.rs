//! Axes: what one scenario key takes across a study.
//!
//! A **grid axis** has a list of values (`values`, or `linspace` / `logspace`); the grid is the
//! product of the grid axes, in file order, the last axis varying fastest. A **random axis**
//! draws one value per sample from a distribution:
//! - `uniform = [a, b]`: $U(a, b)$, $a < b$;
//! - `normal = [μ, σ]`: $\mathcal N(μ, σ^2)$, $σ > 0$;
//! - `log_uniform = [a, b]`: $\exp U(\ln a, \ln b)$, $0 < a < b$.
//!
//! Spaces: `linspace = {start, stop, num}` gives $x_k = x_0 + (x_1 - x_0)\,k/(n-1)$,
//! `logspace` the geometric $x_k = x_0 (x_1/x_0)^{k/(n-1)}$ (start and stop are the values, not
//! exponents; both > 0); $k = 0..n-1$, the end points exact, `num = 1` gives the start. A space
//! is never materialised: its length is `num` and value $k$ is computed when run $k$ needs it,
//! as $x_0 (1 - t) + x_1 t$ with $t = k/(n-1)$ (which cannot overflow for finite ends, unlike
//! $x_0 + (x_1 - x_0) t$ with $x_0 = -10^{308}$, $x_1 = 10^{308}$), so a million-point axis
//! costs nothing until the run count is checked ([`super`], `max_runs`).
//!
//! **Probes** ([`Axis::probes`]): the values checked on the base scenario before any run —
//! every distinct listed value, a space's two ends (every value lies between them), a
//! distribution's ends (μ and μ ± 3σ for a normal). Listed values are deduplicated by their
//! TOML text in a hash set (a 100,000-value list once took a quadratic scan).

// `!(a < b)` is deliberate: a NaN parameter must fail the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::collections::HashSet;

use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::error::{number, Source, StudyError};
use super::key::KeyPath;
use super::spec::{AxisSpec, Space};

/// How an axis's values are stored in the results table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColumnType {
    /// Integers (Int64).
    Int,
    /// Numbers, some or all of them floats (Float64).
    Float,
    /// Booleans.
    Bool,
    /// Strings (Utf8).
    Str,
    /// Arrays or tables, as inline TOML text (Utf8).
    Toml,
}

/// One axis value in a results row.
#[derive(Clone, Debug, PartialEq)]
pub enum AxisValue {
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// A string, or an array/table as inline TOML.
    Str(String),
}

/// A random axis's distribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dist {
    /// $U(a, b)$.
    Uniform(f64, f64),
    /// $\mathcal N(\mu, \sigma^2)$.
    Normal(f64, f64),
    /// $\exp U(\ln a, \ln b)$.
    LogUniform(f64, f64),
}

impl Dist {
    /// One draw.
    pub fn draw(&self, rng: &mut impl Rng) -> f64 {
        match *self {
            // a (1 - u) + b u: finite for any finite a, b (a + (b - a) u overflows for ±1e308)
            Dist::Uniform(a, b) => lerp(a, b, rng.random::<f64>()),
            Dist::Normal(mu, sigma) => Normal::new(mu, sigma).map(|n| n.sample(rng)).unwrap_or(mu),
            Dist::LogUniform(a, b) => lerp(a.ln(), b.ln(), rng.random::<f64>()).exp(),
        }
    }

    /// Values that stand for the distribution when the study is checked before any run: the
    /// interval's ends, or μ and μ ± 3σ.
    pub fn probes(&self) -> Vec<f64> {
        match *self {
            Dist::Uniform(a, b) | Dist::LogUniform(a, b) => vec![a, b],
            Dist::Normal(mu, sigma) => vec![mu, mu - 3.0 * sigma, mu + 3.0 * sigma],
        }
    }
}

/// $x_0 (1 - t) + x_1 t$: exact at $t = 0$ and $t = 1$, and finite for finite ends.
fn lerp(x0: f64, x1: f64, t: f64) -> f64 {
    x0 * (1.0 - t) + x1 * t
}

/// `linspace` / `logspace` values, computed by index (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spacing {
    /// The first value.
    pub start: f64,
    /// The last value.
    pub stop: f64,
    /// Number of values (≥ 1).
    pub num: u64,
    /// Geometric (`logspace`) rather than even (`linspace`).
    pub log: bool,
}

impl Spacing {
    /// Value `k` (`k < num`): the ends exact.
    pub fn value(&self, k: u64) -> f64 {
        if k == 0 {
            return self.start;
        }
        if k + 1 >= self.num {
            return self.stop;
        }
        let t = k as f64 / (self.num - 1) as f64;
        if self.log {
            lerp(self.start.ln(), self.stop.ln(), t).exp()
        } else {
            lerp(self.start, self.stop, t)
        }
    }
}

/// What an axis varies over.
#[derive(Clone, Debug, PartialEq)]
pub enum AxisKind {
    /// A list of values (one grid dimension).
    Grid(Vec<toml::Value>),
    /// A `linspace` / `logspace` (one grid dimension, values computed by index).
    Space(Spacing),
    /// A distribution, one draw per sample.
    Random(Dist),
}

/// One axis of a study.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// The scenario key it sets (the column's name).
    pub key: KeyPath,
    /// Its values or distribution.
    pub kind: AxisKind,
    /// Its column type.
    pub column: ColumnType,
    /// The axis's key path in the study file (`axis[2]`).
    pub(crate) origin: String,
    /// The study key of its values (`axis[2].values`, `axis[2].uniform`, …).
    pub(crate) values_path: String,
}

impl Axis {
    /// Checks and expands `spec`, the `i`-th `[[axis]]`.
    pub(crate) fn from_spec(spec: &AxisSpec, i: usize, src: &Source) -> Result<Self, StudyError> {
        let origin = format!("axis[{i}]");
        let key = KeyPath::parse(&spec.key).map_err(|m| src.at(&format!("{origin}.key"), m))?;
        let mut given = Vec::new();
        for (name, present) in [
            ("values", spec.values.is_some()),
            ("linspace", spec.linspace.is_some()),
            ("logspace", spec.logspace.is_some()),
            ("uniform", spec.uniform.is_some()),
            ("normal", spec.normal.is_some()),
            ("log_uniform", spec.log_uniform.is_some()),
        ] {
            if present {
                given.push(name);
            }
        }
        let [which] = given[..] else {
            return Err(src.at(
                &origin,
                format!(
                    "give exactly one of `values`, `linspace`, `logspace`, `uniform`, `normal`, \
                     `log_uniform` (got {})",
                    if given.is_empty() {
                        "none".to_owned()
                    } else {
                        given.join(", ")
                    }
                ),
            ));
        };
        let values_path = format!("{origin}.{which}");
        let at = |m: String| src.at(&values_path, m);
        let finite2 = |[a, b]: [f64; 2]| -> Result<(f64, f64), StudyError> {
            if a.is_finite() && b.is_finite() {
                Ok((a, b))
            } else {
                Err(at(format!(
                    "parameters must be finite (got [{}, {}])",
                    number(a),
                    number(b)
                )))
            }
        };
        let (kind, column) = match which {
            "values" => {
                let values = spec.values.clone().unwrap_or_default();
                if values.is_empty() {
                    return Err(at("empty axis: give at least one value".into()));
                }
                let column = column_type(&values);
                (AxisKind::Grid(values), column)
            }
            "linspace" | "logspace" => {
                let s = spec.linspace.or(spec.logspace).unwrap_or(Space {
                    start: 0.0,
                    stop: 0.0,
                    num: 0,
                });
                let spacing = space(&s, which == "logspace").map_err(at)?;
                (AxisKind::Space(spacing), ColumnType::Float)
            }
            _ => {
                let dist = match which {
                    "uniform" => {
                        let (a, b) = finite2(spec.uniform.unwrap_or_default())?;
                        if !(a < b) {
                            return Err(at(format!(
                                "uniform needs a < b (got [{}, {}])",
                                number(a),
                                number(b)
                            )));
                        }
                        Dist::Uniform(a, b)
                    }
                    "normal" => {
                        let (mu, sigma) = finite2(spec.normal.unwrap_or_default())?;
                        if !(sigma > 0.0) {
                            return Err(at(format!(
                                "normal = [mu, sigma] needs sigma > 0 (got {})",
                                number(sigma)
                            )));
                        }
                        // the probes (and 99.7 % of the draws) lie within mu ± 3 sigma
                        if !(mu - 3.0 * sigma).is_finite() || !(mu + 3.0 * sigma).is_finite() {
                            return Err(at(format!(
                                "normal = [mu, sigma] needs mu ± 3 sigma finite (got [{}, {}])",
                                number(mu),
                                number(sigma)
                            )));
                        }
                        Dist::Normal(mu, sigma)
                    }
                    _ => {
                        let (a, b) = finite2(spec.log_uniform.unwrap_or_default())?;
                        if !(a > 0.0 && a < b) {
                            return Err(at(format!(
                                "log_uniform needs 0 < a < b (got [{}, {}])",
                                number(a),
                                number(b)
                            )));
                        }
                        Dist::LogUniform(a, b)
                    }
                };
                (AxisKind::Random(dist), ColumnType::Float)
            }
        };
        Ok(Self {
            key,
            kind,
            column,
            origin,
            values_path,
        })
    }

    /// Number of grid values (1 for a random axis: it does not multiply the grid).
    pub fn grid_len(&self) -> u64 {
        match &self.kind {
            AxisKind::Grid(v) => v.len() as u64,
            AxisKind::Space(s) => s.num,
            AxisKind::Random(_) => 1,
        }
    }

    /// Grid value `k` (`k < grid_len()`) as applied to the scenario; `None` for a random axis.
    pub fn grid_value(&self, k: u64) -> Option<toml::Value> {
        match &self.kind {
            AxisKind::Grid(v) => v.get(usize::try_from(k).ok()?).map(|x| self.applied(x)),
            AxisKind::Space(s) => Some(toml::Value::Float(s.value(k))),
            AxisKind::Random(_) => None,
        }
    }

    /// The study key whose length sets [`Axis::grid_len`] (`axis[1].values`,
    /// `axis[1].linspace.num`), for messages.
    pub(crate) fn len_path(&self) -> String {
        match &self.kind {
            AxisKind::Space(_) => format!("{}.num", self.values_path),
            _ => self.values_path.clone(),
        }
    }

    /// The values checked alone on the base before any run (see the module doc), each with the
    /// study key it is located at.
    pub(crate) fn probes(&self) -> Vec<(String, toml::Value)> {
        match &self.kind {
            AxisKind::Grid(v) => {
                let mut seen: HashSet<String> = HashSet::new();
                let listed = self.values_path.ends_with(".values");
                v.iter()
                    .enumerate()
                    .filter(|(_, x)| seen.insert(x.to_string()))
                    .map(|(j, x)| {
                        let at = if listed {
                            format!("{}[{j}]", self.values_path)
                        } else {
                            self.values_path.clone()
                        };
                        (at, self.applied(x))
                    })
                    .collect()
            }
            AxisKind::Space(s) => {
                let mut ends = vec![(format!("{}.start", self.values_path), s.start)];
                if s.num > 1 {
                    ends.push((format!("{}.stop", self.values_path), s.stop));
                }
                ends.into_iter()
                    .map(|(at, x)| (at, toml::Value::Float(x)))
                    .collect()
            }
            AxisKind::Random(d) => d
                .probes()
                .into_iter()
                .map(|x| (self.values_path.clone(), toml::Value::Float(x)))
                .collect(),
        }
    }

    /// True for a random axis.
    pub fn is_random(&self) -> bool {
        matches!(self.kind, AxisKind::Random(_))
    }

    /// `value` as this axis's column value.
    pub fn column_value(&self, value: &toml::Value) -> AxisValue {
        match (self.column, value) {
            (ColumnType::Int, toml::Value::Integer(i)) => AxisValue::Int(*i),
            (ColumnType::Float, toml::Value::Integer(i)) => AxisValue::Float(*i as f64),
            (ColumnType::Float, toml::Value::Float(x)) => AxisValue::Float(*x),
            (ColumnType::Bool, toml::Value::Boolean(b)) => AxisValue::Bool(*b),
            (ColumnType::Str, toml::Value::String(s)) => AxisValue::Str(s.clone()),
            (_, v) => AxisValue::Str(inline_toml(v)),
        }
    }

    /// The value applied to the scenario: a mixed integer/float list is applied as floats.
    pub fn applied(&self, value: &toml::Value) -> toml::Value {
        match (self.column, value) {
            (ColumnType::Float, toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
            (_, v) => v.clone(),
        }
    }
}

/// A value as inline TOML (`[0.0, 6.0, 0.0]`, `"east-down"`).
pub fn inline_toml(v: &toml::Value) -> String {
    v.to_string()
}

/// A value for a message: as [`inline_toml`], but every float by [`number`] (`-1e308`, not the
/// 309 characters TOML writes).
pub(crate) fn shown(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => number(*x),
        toml::Value::Array(a) => {
            let items: Vec<String> = a.iter().map(shown).collect();
            format!("[{}]", items.join(", "))
        }
        other => inline_toml(other),
    }
}

fn column_type(values: &[toml::Value]) -> ColumnType {
    use toml::Value as V;
    if values.iter().all(|v| matches!(v, V::Integer(_))) {
        ColumnType::Int
    } else if values
        .iter()
        .all(|v| matches!(v, V::Integer(_) | V::Float(_)))
    {
        ColumnType::Float
    } else if values.iter().all(|v| matches!(v, V::Boolean(_))) {
        ColumnType::Bool
    } else if values.iter().all(|v| matches!(v, V::String(_))) {
        ColumnType::Str
    } else {
        ColumnType::Toml
    }
}

fn space(s: &Space, log: bool) -> Result<Spacing, String> {
    if s.num == 0 {
        return Err("empty axis: num must be ≥ 1".into());
    }
    if !(s.start.is_finite() && s.stop.is_finite()) {
        return Err(format!(
            "start and stop must be finite (got {}, {})",
            number(s.start),
            number(s.stop)
        ));
    }
    if log && !(s.start > 0.0 && s.stop > 0.0) {
        return Err(format!(
            "logspace needs start > 0 and stop > 0 (got {}, {})",
            number(s.start),
            number(s.stop)
        ));
    }
    Ok(Spacing {
        start: s.start,
        stop: s.stop,
        num: s.num,
        log,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(s: &Space, log: bool) -> Result<Vec<f64>, String> {
        let sp = space(s, log)?;
        Ok((0..sp.num).map(|k| sp.value(k)).collect())
    }

    #[test]
    fn spaces_hit_their_end_points() {
        let sp = |start, stop, num| Space { start, stop, num };
        assert_eq!(
            values(&sp(0.0, 1.0, 5), false).unwrap(),
            vec![0.0, 0.25, 0.5, 0.75, 1.0]
        );
        let v = values(&sp(1e-3, 1e-1, 3), true).unwrap();
        assert_eq!((v[0], v[2]), (1e-3, 1e-1));
        assert!((v[1] - 1e-2).abs() < 1e-15);
        assert_eq!(values(&sp(2.0, 3.0, 1), false).unwrap(), vec![2.0]);
        assert!(space(&sp(0.0, 1.0, 3), true).is_err());
        assert!(space(&sp(0.0, 1.0, 0), false).is_err());
        // the widest finite range: every value finite (x0 + (x1 - x0) t overflowed to inf)
        let v = values(&sp(-1e308, 1e308, 5), false).unwrap();
        assert_eq!(v, vec![-1e308, -5e307, 0.0, 5e307, 1e308]);
        // a space is never materialised: a 10^18-point axis is computed by index
        let huge = space(&sp(0.0, 1.0, 1_000_000_000_000_000_001), false).unwrap();
        assert_eq!(huge.value(500_000_000_000_000_000), 0.5);
    }

    #[test]
    fn uniform_draws_of_the_widest_range_are_finite() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..1000 {
            let x = Dist::Uniform(-1e308, 1e308).draw(&mut rng);
            assert!(x.is_finite() && x.abs() <= 1e308, "{x}");
        }
    }

    #[test]
    fn draws_stay_in_their_support() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for _ in 0..2000 {
            let x = Dist::LogUniform(0.5, 2.0).draw(&mut rng);
            lo = lo.min(x);
            hi = hi.max(x);
            let u = Dist::Uniform(-1.0, 1.0).draw(&mut rng);
            assert!((-1.0..1.0).contains(&u));
        }
        assert!(lo >= 0.5 && hi <= 2.0 && lo < 0.52 && hi > 1.9, "{lo} {hi}");
        // log-uniform: ln x uniform on [ln 0.5, ln 2], so P(x < 1) = 1/2
        let below = (0..4000)
            .filter(|_| Dist::LogUniform(0.5, 2.0).draw(&mut rng) < 1.0)
            .count();
        assert!((below as f64 / 4000.0 - 0.5).abs() < 0.03, "{below}");
    }
}
