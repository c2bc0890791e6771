//! The preflight of a run configuration: what can be known before the first step is checked
//! here, once, by [`Scenario::compile`] (its last step) — so that `smqt check`, `smqt run`, Python's `smqt.run`
//! and `smqt.Simulation` refuse the same inputs with the same message (exit code 2 in the CLI),
//! before any log is created.
//!
//! 1. **Run length** ([`check_duration`]): at least one control period is simulated
//!    (`duration` ≥ 1 / `rates.control`, in whole physics steps), and at most `max_duration`
//!    (default [`DEFAULT_MAX_DURATION`] = 1 h), with the expected log size in the message; a
//!    longer run is an explicit choice (`max_duration` in the scenario). The physics step count
//!    is bounded too ([`MAX_PHYSICS_STEPS`], [`MAX_STEPS_PER_CONTROL`]): the bound in seconds
//!    does not bound the work when `rates.physics` is huge.
//! 2. **Sensor latency** not longer than the run: otherwise the controller never sees a
//!    measurement after the initial one.
//! 3. **The initial state** inside the loop's divergence bounds (tip error, tilt) and the
//!    plant's runaway bound on position: otherwise the run stops as diverged at t = 0.
//! 4. **Gain scale** ([`check_gain_scale`]): the tool law's terms over the states the run admits
//!    (tip error ≤ `plant.max_tip_error`, speeds ≤ `plant.max_speed`, rates ≤
//!    `plant.max_angular_rate`) stay finite: no gain so large that the desired wrench or the
//!    Lyapunov value overflows.
//! 5. **Hover** ([`check_hover`]): the wrench of the tool at rest on its reference at t = 0 (the
//!    law's, i.e. the weight and its moment) must be allocatable exactly under the cones and the
//!    thrust limits; otherwise no allocation of the run can hold the tool (thrust/weight below 1,
//!    a cone axis pointing up, a quadrotor too heavy to lift) and `smqt design` would say so.
//! 6. **The first control period** ([`first_period`]), run dry on a copy of the loop with no
//!    recorder: the loop builds (controller, allocator, attitude loop, plant), the first tool
//!    tick's wrench, thrusts and residual and the rotor commands are finite, and the period does
//!    not diverge. This is the backstop for what the field checks above do not name.
//!
//! [`Scenario::compile`]: crate::scenario::Scenario::compile

// `!(x <= limit)` is deliberate: a NaN must fail a bound.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use smqt_core::shown::{fixed, Num};
use smqt_core::{so3, Real, Vec3};

use crate::closed_loop::{ClosedLoop, RunError, ToolCommand};
use crate::config::{CompiledScenario, RunConfig};
use crate::error::ScenarioError;
use crate::record::NullRecorder;
use crate::scenario::{Scenario, DEFAULT_MAX_DURATION};

/// The values a run configuration was compiled from, as the scenario wrote them: for the
/// messages (which quote the file), and `max_duration`, which only the file has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AsWritten {
    /// `duration` (s).
    pub duration: Real,
    /// `max_duration` (s), if given.
    pub max_duration: Option<Real>,
    /// `sensors.latency` (s).
    pub latency: Real,
    /// `plant.max_tip_error` (m).
    pub max_tip_error: Real,
    /// `plant.max_tilt_deg` (degrees).
    pub max_tilt_deg: Real,
}

impl Scenario {
    /// Validates the scenario once and compiles it for its number of quadrotors.
    pub fn compile(&self) -> Result<CompiledScenario, ScenarioError> {
        crate::error::positive("duration", self.duration)?;
        let n = self.quad_count()?;
        if n < 2 {
            return Err(ScenarioError::new(
                "model.attachments",
                format!("at least two quadrotors are needed (got {n})"),
            ));
        }
        crate::with_quad_count!(n, N => self.compile_n::<N>().map(CompiledScenario::from), else Err(
            ScenarioError::new("model.attachments", crate::sizes::unsupported_message(n)),
        ))
    }

    /// Validates the scenario and compiles it for `N` quadrotors (an error when it has another
    /// number): the compile step into the run-configuration layer (`scenario/compile.rs`), then
    /// every preflight check ([`check`]) on the built configuration.
    pub fn compile_n<const N: usize>(&self) -> Result<RunConfig<N>, ScenarioError> {
        let config = self.config_n::<N>()?;
        check(
            &AsWritten {
                duration: self.duration,
                max_duration: self.max_duration,
                latency: self.sensors.latency,
                max_tip_error: self.plant.max_tip_error,
                max_tilt_deg: self.plant.max_tilt_deg,
            },
            &config,
        )?;
        Ok(config)
    }

    /// Checks every value (by compiling, [`Scenario::compile`]); the error names the first bad
    /// field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.compile().map(|_| ())
    }
}

/// Every preflight check of `config` (compiled from `s`), in the order of the module doc.
pub fn check<const N: usize>(s: &AsWritten, config: &RunConfig<N>) -> Result<(), ScenarioError> {
    check_duration(s, config)?;
    check_latency(s, config)?;
    check_initial(s, config)?;
    check_gain_scale(config)?;
    check_hover(config)?;
    first_period(config)
}

/// Most physics steps of one run: rapier steps an SmQT at about 1e5 per second, so 1e9 steps
/// are hours of wall time (and `smqt check`'s dry control period must stay short too).
pub const MAX_PHYSICS_STEPS: u64 = 1_000_000_000;
/// Most physics steps per control period (the dry first period of [`first_period`] runs one).
pub const MAX_STEPS_PER_CONTROL: u64 = 100_000;

/// Item 5: the weight at rest on the reference is allocatable exactly (module doc). The wrench
/// is gravity's at the reference attitude $R_0$ (eq. 4 at rest: $U = G$), $[m g R_0^\top e_3;\
/// g\, s \times R_0^\top e_3]$ with $s = \sum m_i r_i$ — not the law's output, so that a huge
/// gain is refused at its key (item 4) and never blamed on the model here.
pub(crate) fn check_hover<const N: usize>(c: &RunConfig<N>) -> Result<(), ScenarioError> {
    use smqt_core::alloc::AllocationStatus;
    use smqt_core::trajectory::Trajectory;
    let r = c.reference.sample(0.0);
    let g = c.model.gravity();
    let m = c.model.mass_total();
    let lift: Real = c
        .model
        .params()
        .quadrotors
        .iter()
        .map(|q| q.thrust_max())
        .sum();
    check_weight(g, m, lift)?;
    check_reference_path(c)?;
    let e3 = r.attitude.inverse() * Vec3::z();
    let wrench = smqt_core::Wrench::new(
        e3 * (c.model.mass_total() * g),
        c.model.first_moment().cross(&e3) * g,
    );
    if !(wrench
        .force
        .iter()
        .chain(wrench.moment.iter())
        .all(|x| x.is_finite()))
    {
        return Ok(()); // an overflowing model is item 6's (and validation's) to report
    }
    let mut allocator = match crate::tick::build_allocator(c) {
        Ok(a) => a,
        Err(_) => return Ok(()), // likewise
    };
    let weight = m * g;
    let a = allocator.allocate(&wrench);
    if a.status == AllocationStatus::Optimal {
        return check_first_wrench(c, allocator.as_mut());
    }
    Err(ScenarioError::new(
        "model",
        format!(
            "the tool cannot hover: the joint cones and thrust limits cannot hold the tool's \
             weight ({} N) at rest on its reference (the allocation leaves a residual of {} N, \
             {} N·m): a cone axis pointing up, a cone too narrow, or a quadrotor too heavy for \
             its own thrust; `smqt design` shows the capability",
            fixed(weight, 3),
            fixed(a.residual.force.norm(), 3),
            fixed(a.residual.moment.norm(), 3)
        ),
    ))
}

/// The least gravity a run admits (m/s²): a hundredth of the Earth's (the Moon's is 1.62).
pub const MIN_GRAVITY: Real = 0.1;

/// The weight rule, before any allocation (`smqt design --optimize` applies it to its base
/// model too): gravity of at least [`MIN_GRAVITY`] — the joint cones push the tool only along
/// their axes, and its weight is what it is driven down against (at g = 0 or 1e-3 m/s² every
/// allocation of an s2qt-rectangle run was infeasible; a negative g is the model's error) — and
/// the quadrotors' thrust limits
/// sum to at least the weight. Thrust/weight comes before the hover allocation: an allocator's
/// tolerance is relative to the wrench, so a weight of 1e301 N against 40 N of thrust must not
/// be left to it.
pub fn check_weight(gravity: Real, mass_total: Real, lift: Real) -> Result<(), ScenarioError> {
    if gravity < MIN_GRAVITY {
        return Err(ScenarioError::new(
            "model.gravity",
            format!(
                "must be at least {MIN_GRAVITY} m/s² (got {}): the joint cones push the tool only \
                 along their axes, and its weight is what it is driven down against; with less, \
                 the feedback's downward corrections exceed the weight and are not allocatable \
                 (at 1e-3 m/s² every allocation of an s2qt-rectangle run was infeasible)",
                Num(gravity)
            ),
        ));
    }
    let weight = mass_total * gravity;
    if lift < weight {
        return Err(ScenarioError::new(
            "model",
            format!(
                "the tool cannot hover: the quadrotors' thrust limits sum to {} N, below the \
                 weight of {} N ({} kg at gravity {} m/s²): thrust/weight {} < 1",
                fixed(lift, 3),
                fixed(weight, 3),
                fixed(mass_total, 3),
                Num(gravity),
                fixed(lift / weight, 2)
            ),
        ));
    }
    Ok(())
}

/// The longest stretch of the reference [`check_reference_path`] samples (s): references
/// repeat (a rectangle's period is seconds), and a run made long with `max_duration` must not
/// be sampled for hours.
const REFERENCE_SAMPLED_S: Real = 600.0;

/// The reference, sampled at the control rate, against what the run can follow:
/// - its tip stays within `plant.max_position` of the origin (a waypoint at 1e300 m made the
///   run diverge at its first tick);
/// - when every joint cone lies within 90° of straight down (the reaction Γᵢ; the thrust
///   within 90° of up) at the reference attitude, the thrusts can only lift: the tool's
///   downward acceleration is at most g, and a reference whose tip accelerates down faster
///   cannot be followed.
fn check_reference_path<const N: usize>(c: &RunConfig<N>) -> Result<(), ScenarioError> {
    use smqt_core::trajectory::Trajectory;
    let g = c.model.gravity();
    let dt = 1.0 / c.timing.control_rate;
    let steps = (c.duration.min(REFERENCE_SAMPLED_S) / dt).ceil().min(1e6) as usize;
    for k in 0..=steps {
        let t = k as Real * dt;
        let r = c.reference.sample(t);
        let reach = shown_norm(&r.tip_position);
        if !(reach <= c.plant.limits.max_position) {
            return Err(ScenarioError::new(
                "reference",
                format!(
                    "the reference takes the tip {} m from the origin at t = {} s, beyond \
                     plant.max_position = {} m, where the run stops",
                    Num(reach),
                    fixed(t, 3),
                    Num(c.plant.limits.max_position)
                ),
            ));
        }
        let down = r.tip_acceleration.z;
        if down < g {
            continue;
        }
        // Γᵢ is the thrust's reaction on the joint (a hovering Γᵢ ∥ +e₃, down): a thrust can
        // only lift when its whole cone is within 90° of straight down, world
        let lifts_only = c.model.cones().iter().all(|cone| {
            let down_component = (r.attitude * cone.axis).z;
            down_component.clamp(-1.0, 1.0).acos() + cone.half_angle <= core::f64::consts::FRAC_PI_2
        });
        if lifts_only {
            return Err(ScenarioError::new(
                "reference",
                format!(
                    "the tip is to accelerate down at {} m/s² at t = {} s, faster than \
                     gravity ({} m/s²): every joint cone is within 90° of up, so the thrusts \
                     can only lift and the tool falls at most at g; slow the reference down, \
                     or check model.gravity",
                    fixed(down, 3),
                    fixed(t, 3),
                    Num(g)
                ),
            ));
        }
    }
    Ok(())
}

/// |v| for a message, without overflow: the scaled norm max|vᵢ| · |v / max|vᵢ|| stays finite for
/// every finite `v` whose norm is (a tip 1e300 m away prints `1e300`, not `inf`).
fn shown_norm(v: &Vec3) -> Real {
    let m = v.amax();
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    m * (v / m).norm()
}

/// A count for a message: `{:.3e}`, or "more than 1.8e308" when the product overflowed.
fn shown_count(x: Real) -> String {
    if x.is_finite() {
        format!("{x:.3e}")
    } else {
        "more than 1.8e308".into()
    }
}

/// After item 5: the law's first wrench, the tool at rest on its reference, must be allocatable
/// too when the weight is. What differs from the weight is the gains times the reference's
/// motion at t = 0, so a failure here is the gains' (a gain of 1e300 passes item 4, whose bound
/// is finiteness): refused at `controller.gains`.
fn check_first_wrench<const N: usize>(
    c: &RunConfig<N>,
    allocator: &mut dyn smqt_core::alloc::Allocate<N>,
) -> Result<(), ScenarioError> {
    use smqt_core::alloc::AllocationStatus;
    use smqt_core::control::ToolController;
    use smqt_core::trajectory::Trajectory;
    let r = c.reference.sample(0.0);
    let state =
        smqt_core::ToolState::at_rest(r.tip_position - r.attitude * c.model.tip(), r.attitude);
    let law = c.tool_law()?;
    let Ok((wrench, _)) = law.update(&state, &r, None) else {
        return Ok(()); // a law that fails here is item 6's to report
    };
    if allocator.allocate(&wrench).status == AllocationStatus::Optimal {
        return Ok(());
    }
    Err(ScenarioError::new(
        "controller.gains",
        format!(
            "the law's first wrench ({} N, {} N·m, the tool at rest on the reference at t = 0) \
             is beyond what the cones and thrust limits can produce, although they hold the \
             weight: gains too large for the reference's motion",
            fixed(shown_norm(&wrench.force), 3),
            fixed(shown_norm(&wrench.moment), 3)
        ),
    ))
}

/// Bytes of MCAP log per recorded frame, roughly: measured on the built-ins (about 1.7 kB for
/// two quadrotors, 2.1 kB for three: 900 B + 400 B per quadrotor). For the message only.
fn bytes_per_frame(n: usize) -> Real {
    900.0 + 400.0 * n as Real
}

/// `bytes` as "12.3 GB" (decimal units).
fn human_bytes(bytes: Real) -> String {
    if !bytes.is_finite() {
        return format!("{} B", shown_count(bytes));
    }
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = bytes;
    let mut k = 0;
    while v >= 1000.0 && k + 1 < units.len() {
        v /= 1000.0;
        k += 1;
    }
    if k + 1 == units.len() && v >= 1000.0 {
        return format!("{bytes:.1e} B");
    }
    format!("{v:.1} {}", units[k])
}

/// `seconds` as the largest sensible unit ("80.0 days").
fn human_time(seconds: Real) -> String {
    if !seconds.is_finite() {
        return format!("{} s", shown_count(seconds));
    }
    for (unit, s) in [
        ("years", 365.25 * 86400.0),
        ("days", 86400.0),
        ("h", 3600.0),
    ] {
        if seconds >= s {
            return format!("{} {unit}", fixed(seconds / s, 1));
        }
    }
    format!("{} s", Num(seconds))
}

/// Item 1: at least one control period, at most `max_duration`.
pub(crate) fn check_duration<const N: usize>(
    s: &AsWritten,
    c: &RunConfig<N>,
) -> Result<(), ScenarioError> {
    let t = &c.timing;
    if t.total_steps < t.control_div {
        let period = t.control_div as Real * t.dt;
        return Err(ScenarioError::new(
            "duration",
            format!(
                "{} s is shorter than one control period ({} s at rates.control = {} Hz): \
                 nothing would be simulated",
                Num(s.duration),
                Num(period),
                Num(t.control_rate)
            ),
        ));
    }
    let max = match s.max_duration {
        Some(m) => {
            crate::error::positive("max_duration", m)?;
            m
        }
        None => DEFAULT_MAX_DURATION,
    };
    if s.duration > max {
        let frames = (s.duration * t.control_rate / t.log_decimation as Real).floor();
        let log = frames * bytes_per_frame(N);
        return Err(ScenarioError::new(
            "duration",
            format!(
                "{} s ({}) is longer than max_duration = {} s: {} physics steps and \
                 {} frames, about {} of log; set `max_duration = {}` in the scenario \
                 to run it anyway",
                Num(s.duration),
                human_time(s.duration),
                Num(max),
                shown_count(s.duration * t.physics_rate),
                shown_count(frames),
                human_bytes(log),
                Num(s.duration)
            ),
        ));
    }
    // per control period always (the dry first period runs one); per run unless `max_duration`
    // was set, the explicit choice of a long run
    let too_many_per_run = s.max_duration.is_none() && t.total_steps > MAX_PHYSICS_STEPS;
    if too_many_per_run || t.control_div > MAX_STEPS_PER_CONTROL {
        return Err(ScenarioError::new(
            "rates.physics",
            format!(
                "{} Hz over {} s is {} physics steps ({} per control period): at \
                 most {:.0e} per control period, and {:.0e} per run unless `max_duration` is set \
                 (rapier takes about 1e5 steps per second); lower rates.physics",
                Num(t.physics_rate),
                Num(s.duration),
                // from the rates, not the step counts (which saturate at u64::MAX)
                shown_count(s.duration * t.physics_rate),
                shown_count(t.physics_rate / t.control_rate),
                MAX_STEPS_PER_CONTROL as Real,
                MAX_PHYSICS_STEPS as Real
            ),
        ));
    }
    Ok(())
}

/// Item 2: the controller must see a measurement taken during the run.
pub(crate) fn check_latency<const N: usize>(
    s: &AsWritten,
    c: &RunConfig<N>,
) -> Result<(), ScenarioError> {
    if c.sensors.latency_steps > c.timing.total_steps {
        return Err(ScenarioError::new(
            "sensors.latency",
            format!(
                "{} s is longer than the run (duration = {} s): the controller would never see \
                 a measurement taken during the run",
                Num(s.latency),
                Num(s.duration)
            ),
        ));
    }
    Ok(())
}

/// Item 3: the initial state inside the divergence bounds and the runaway bound on position.
pub(crate) fn check_initial<const N: usize>(
    s: &AsWritten,
    c: &RunConfig<N>,
) -> Result<(), ScenarioError> {
    let ref0 = {
        use smqt_core::trajectory::Trajectory;
        c.reference.sample(0.0)
    };
    let x0 = &c.initial_tool;
    let d = c.model.tip();
    let e = (x0.position + x0.attitude * d - ref0.tip_position).norm();
    if !(e <= c.bounds.max_tip_error) {
        return Err(ScenarioError::new(
            "initial.tip_offset",
            format!(
                "the tip starts {} m from the reference, beyond plant.max_tip_error = {} m: \
                 the run would stop as diverged at t = 0",
                fixed(
                    shown_norm(&(x0.position + x0.attitude * d - ref0.tip_position)),
                    3
                ),
                Num(s.max_tip_error)
            ),
        ));
    }
    let tilt = so3::angle_between_vectors(&(x0.attitude * Vec3::z()), &(ref0.attitude * Vec3::z()));
    if !(tilt <= c.bounds.max_tilt) {
        return Err(ScenarioError::new(
            "initial.attitude_offset_deg",
            format!(
                "the tool starts tilted {} deg from the reference, beyond plant.max_tilt_deg \
                 = {} deg: the run would stop as diverged at t = 0",
                fixed(tilt.to_degrees(), 3),
                Num(s.max_tilt_deg)
            ),
        ));
    }
    let max_position = c.plant.limits.max_position;
    let farthest = (0..N)
        .map(|i| (x0.position + x0.attitude * c.model.r(i)).norm())
        .fold(x0.position.norm(), Real::max);
    if !(farthest <= max_position) {
        let shown_farthest = (0..N)
            .map(|i| shown_norm(&(x0.position + x0.attitude * c.model.r(i))))
            .fold(shown_norm(&x0.position), Real::max);
        return Err(ScenarioError::new(
            "plant.max_position",
            format!(
                "a body starts {} m from the origin, beyond plant.max_position = {} m (the \
                 reference at t = 0 minus the tip offset model.tip): the run would stop at t = 0",
                Num(shown_farthest),
                Num(max_position)
            ),
        ));
    }
    Ok(())
}

/// Item 4: with $E$ the largest error, speed or rate the run admits (`plant.max_tip_error`,
/// `plant.max_speed`, `plant.max_angular_rate`, at least 1) and
/// $W = \max(1, m)\,\max(1, |d|)\,E^2$, the tool law's gain terms (Theorems 1/2:
/// $k_e e_y$ and $\tfrac12 k_e |e_y|^2$, $k_x \dot e_x$ with $\dot e_x \ni k_y e_y$,
/// $\ddot x_d \ni k_y \dot e_y$, $k_\omega e_\omega$, $k_R e_R$) are bounded by
/// $\{k_e, k_x, k_x k_y, k_y^2, k_\omega, k_R\} \cdot W$; each must be finite, or the desired
/// wrench and V overflow on some admitted state. The error names the gain (the larger of $k_x$,
/// $k_y$ for their product).
pub(crate) fn check_gain_scale<const N: usize>(c: &RunConfig<N>) -> Result<(), ScenarioError> {
    let g = c.controller.gains();
    let l = &c.plant.limits;
    let e = c
        .bounds
        .max_tip_error
        .max(l.max_speed)
        .max(l.max_angular_rate)
        .max(1.0);
    let w = c.model.mass_total().max(1.0) * c.model.tip().norm().max(1.0) * e * e;
    let xy = if g.k_x >= g.k_y {
        ("k_x", g.k_x)
    } else {
        ("k_y", g.k_y)
    };
    for (name, value, term) in [
        ("k_e", g.k_e, g.k_e),
        ("k_x", g.k_x, g.k_x),
        (xy.0, xy.1, g.k_x * g.k_y),
        ("k_y", g.k_y, g.k_y * g.k_y),
        ("k_omega", g.k_omega, g.k_omega),
        ("k_r", g.k_r, g.k_r),
    ] {
        if !(term * w).is_finite() {
            return Err(ScenarioError::new(
                format!("controller.gains.{name}"),
                format!(
                    "too large (got {value:e}): the law's wrench over the states the run admits \
                     (tip error up to plant.max_tip_error, speeds up to plant.max_speed, rates \
                     up to plant.max_angular_rate) overflows a 64-bit float"
                ),
            ));
        }
    }
    Ok(())
}

/// Item 5: the first control period, dry (a copy of the loop, no recorder).
pub(crate) fn first_period<const N: usize>(c: &RunConfig<N>) -> Result<(), ScenarioError> {
    let fails = |path: &str, what: String| {
        ScenarioError::new(
            path,
            format!("the first control period fails before anything is recorded: {what}"),
        )
    };
    let mut lp = match ClosedLoop::new(c.clone()) {
        Ok(lp) => lp,
        Err(RunError::Scenario(e)) => return Err(e),
        Err(e) => return Err(fails("model", e.to_string())),
    };
    // a non-finite controller or actuator output is a divergence of the loop (never recorded)
    match lp.step(ToolCommand::Controller, &mut NullRecorder) {
        Ok(_) => Ok(()),
        Err(RunError::Scenario(e)) => Err(e),
        Err(e) => Err(fails("plant", e.to_string())),
    }
}
