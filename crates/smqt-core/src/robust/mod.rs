//! Latency compensation and disturbance estimation around the paper's tool laws (beyond the
//! paper; derivation and proof in docs/ROBUST.md).
//!
//! Per tool tick, with the measurement $x(t_m)$ of time $t_m \le t$ and the commands of the last
//! periods ([`history::WrenchHistory`], each with the time it starts to act):
//! 1. **observe** ([`observer::MomentumObserver`]): the generalised-momentum observer takes
//!    $x(t_m)$ and the control action that acted up to $t_m$ → $\hat F_e$, the external wrench
//!    beyond the measured tip force;
//! 2. **predict** ([`predictor::predict`]): eq. (4) from $x(t_m)$ to $t + \tau_a$, the time the
//!    command computed now starts to act ($\tau_a$ the actuation delay: link and autopilot), under
//!    the commands acting in that window and $\hat F_e$ → $\hat x(t + \tau_a)$;
//! 3. the tool law (Theorem 1 or 2) on $\hat x$ with $\hat F_e$ compensated
//!    ([`crate::control::ToolController::update_compensated`]), clipped to
//!    [`RobustConfig::max_force`] and [`RobustConfig::max_torque`]; for an S2QT the moment about
//!    the joint line, which two quadrotors cannot produce, is reported
//!    ([`RobustOutput::unactuated_estimate`]) and removed by the law as any other;
//! 4. **record** the wrench of the *allocated* thrusts as acting from $t + \tau_a$.
//!
//! With prediction and estimation both off, [`crate::stack::ToolStack`] runs the paper's law
//! exactly as before (bit for bit): this module is not called.

pub mod history;
pub mod latency;
pub mod observer;
pub mod predictor;

use crate::{ExternalWrench, Real, Rot3, SmqtModel, ToolState, Vec3, Wrench};
use history::{WrenchHistory, HISTORY_LEN};
use observer::MomentumObserver;

/// The settings of the robust layer (scenario `[controller.robust]`, docs/ROBUST.md).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct RobustConfig {
    /// Predict the state over the measurement's age and the actuation delay.
    pub predict: bool,
    /// $\tau_a$ (s, ≥ 0): from a command's computation to its action on the tool (setpoint link,
    /// autopilot); 0 in simulation, where a command acts from its tick.
    pub actuation_delay: Real,
    /// Longest RK4 step of the prediction (s, > 0); the commands inside a step enter as their
    /// least-squares line (`predictor`, module doc), so one 50-ms step is accurate to µm.
    pub max_step: Real,
    /// $K_o$ (1/s, ≥ 0): the observer's bandwidth; 0 turns estimation off. With
    /// `observer_integral_gain`, $K_1$ of the second-order observer.
    pub observer_gain: Real,
    /// $K_2$ (1/s², ≥ 0): the second-order observer's integral stage, $r = K_1q + K_2\int q$
    /// (docs/ROBUST.md, "The second-order observer"); 0 = the first-order observer.
    pub observer_integral_gain: Real,
    /// $\tau$ (s, ≥ 0): the second-order estimate's lead, $\hat d = r + \tau K_2 q \approx
    /// d(t + \tau)$, for the lag between an estimate and the thrust it sets; needs $K_2 > 0$.
    pub observer_lead: Real,
    /// Largest compensated force $|\hat f_e|$ (N, > 0); a larger estimate is scaled down.
    pub max_force: Real,
    /// Largest compensated torque $|\hat\tau_e|$ (N·m, > 0); a larger estimate is scaled down.
    pub max_torque: Real,
}

impl Default for RobustConfig {
    /// Both off; when turned on: 50 ms prediction steps, $K_o$ = 0 (set it), first order, 20 N
    /// and 5 N·m.
    fn default() -> Self {
        Self {
            predict: false,
            actuation_delay: 0.0,
            max_step: 0.05,
            observer_gain: 0.0,
            observer_integral_gain: 0.0,
            observer_lead: 0.0,
            max_force: 20.0,
            max_torque: 5.0,
        }
    }
}

/// Why a [`RobustConfig`] was refused; each names its key.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RobustError {
    /// `actuation_delay` negative or not finite (s).
    ActuationDelay(Real),
    /// `max_step` not positive and finite (s).
    MaxStep(Real),
    /// `observer_gain` negative or not finite (1/s).
    ObserverGain(Real),
    /// `observer_gain` × control period ≥ 1: the discrete observer would ring or diverge.
    ObserverTooFast {
        /// the gain (1/s)
        gain: Real,
        /// the control period (s)
        period: Real,
    },
    /// `max_force` or `max_torque` not positive and finite.
    Limit(&'static str, Real),
    /// `observer_integral_gain` or `observer_lead` negative or not finite, or set without the
    /// stage it needs (`observer_gain` > 0 for the integral, the integral for the lead).
    SecondOrder(&'static str, Real),
    /// $K_2T \ge 2K_1$: the discrete second-order observer is unstable (docs/ROBUST.md).
    IntegralTooFast {
        /// $K_2$ (1/s²)
        integral_gain: Real,
        /// $K_1$ (1/s)
        gain: Real,
        /// the control period (s)
        period: Real,
    },
    /// The horizon (latency + actuation delay) needs more commands than the history holds.
    Horizon {
        /// the horizon (s)
        horizon: Real,
        /// the longest the history covers at this control period (s)
        max: Real,
    },
}

impl core::fmt::Display for RobustError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RobustError::ActuationDelay(v) => {
                write!(
                    f,
                    "actuation_delay = {v}: must be a finite number of seconds >= 0"
                )
            }
            RobustError::MaxStep(v) => write!(f, "max_step = {v}: must be > 0 s and finite"),
            RobustError::ObserverGain(v) => {
                write!(f, "observer_gain = {v}: must be a finite rate >= 0 (1/s)")
            }
            RobustError::ObserverTooFast { gain, period } => write!(
                f,
                "observer_gain = {gain} 1/s with a control period of {period} s: gain x period \
                 must be below 1 (the discrete observer rings above it); lower the gain or raise \
                 the control rate"
            ),
            RobustError::Limit(key, v) => write!(f, "{key} = {v}: must be > 0 and finite"),
            RobustError::SecondOrder(key, v) => write!(
                f,
                "{key} = {v}: must be finite and >= 0; observer_integral_gain needs \
                 observer_gain > 0, observer_lead needs observer_integral_gain > 0"
            ),
            RobustError::IntegralTooFast {
                integral_gain,
                gain,
                period,
            } => write!(
                f,
                "observer_integral_gain = {integral_gain} 1/s² with observer_gain = {gain} 1/s \
                 and a control period of {period} s: integral gain x period must be below \
                 2 x observer_gain (the discrete observer is unstable above it)"
            ),
            RobustError::Horizon { horizon, max } => write!(
                f,
                "latency + actuation_delay = {horizon} s: the command history covers at most \
                 {max} s at these rates ({HISTORY_LEN} entries)"
            ),
        }
    }
}

impl core::error::Error for RobustError {}

impl RobustConfig {
    /// True when neither prediction nor estimation is on (the paper's law runs unchanged).
    pub fn is_off(&self) -> bool {
        !self.predict && self.observer_gain == 0.0
    }

    /// Checks each setting (not the horizon: [`Self::validate_horizon`]).
    pub fn validate(&self) -> Result<(), RobustError> {
        if !(self.actuation_delay.is_finite() && self.actuation_delay >= 0.0) {
            return Err(RobustError::ActuationDelay(self.actuation_delay));
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0) {
            return Err(RobustError::MaxStep(self.max_step));
        }
        if !(self.observer_gain.is_finite() && self.observer_gain >= 0.0) {
            return Err(RobustError::ObserverGain(self.observer_gain));
        }
        let k2 = self.observer_integral_gain;
        if !(k2.is_finite() && k2 >= 0.0) || (k2 > 0.0 && self.observer_gain == 0.0) {
            return Err(RobustError::SecondOrder("observer_integral_gain", k2));
        }
        let lead = self.observer_lead;
        if !(lead.is_finite() && lead >= 0.0) || (lead > 0.0 && k2 == 0.0) {
            return Err(RobustError::SecondOrder("observer_lead", lead));
        }
        if !(self.max_force.is_finite() && self.max_force > 0.0) {
            return Err(RobustError::Limit("max_force", self.max_force));
        }
        if !(self.max_torque.is_finite() && self.max_torque > 0.0) {
            return Err(RobustError::Limit("max_torque", self.max_torque));
        }
        Ok(())
    }

    /// Checks that the history covers the horizon `latency + actuation_delay` with an entry every
    /// `record_period` (s: the control period, or the attitude period when applied thrusts are
    /// recorded), and that the observer is slow enough for the control period `period`
    /// ($K_o T < 1$).
    pub fn validate_horizon(
        &self,
        latency: Real,
        period: Real,
        record_period: Real,
    ) -> Result<(), RobustError> {
        self.validate()?;
        if self.observer_gain * period >= 1.0 {
            return Err(RobustError::ObserverTooFast {
                gain: self.observer_gain,
                period,
            });
        }
        if self.observer_integral_gain * period >= 2.0 * self.observer_gain
            && self.observer_integral_gain > 0.0
        {
            return Err(RobustError::IntegralTooFast {
                integral_gain: self.observer_integral_gain,
                gain: self.observer_gain,
                period,
            });
        }
        // two entries of margin: the one acting at the measurement's time, and jitter
        let max = record_period * (HISTORY_LEN - 2) as Real;
        let horizon = latency + self.actuation_delay;
        if !(horizon.is_finite() && horizon <= max) {
            return Err(RobustError::Horizon { horizon, max });
        }
        Ok(())
    }
}

/// What the robust layer made of one tick's measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustOutput {
    /// The state the law was given: predicted at `t + τ_a`, or the measurement without prediction.
    pub predicted: ToolState,
    /// The prediction horizon $t + \tau_a - t_m$ (s; 0 without prediction).
    pub horizon: Real,
    /// The observer's estimate of the external wrench beyond the measured tip force (zero
    /// without estimation).
    pub estimate: ExternalWrench,
    /// The part of the estimate the law compensates (clipped; zero without estimation).
    pub compensated: ExternalWrench,
    /// S2QT: the estimated moment about the joint line (N·m), which no allocation can produce
    /// and the law does not feed back; 0 for a fully actuated tool.
    pub unactuated_estimate: Real,
}

/// The robust layer's state: the settings, the command history, the observer.
#[derive(Clone, Copy, Debug)]
pub struct Robust {
    config: RobustConfig,
    history: WrenchHistory,
    observer: MomentumObserver,
    /// the front end feeds the observer itself ([`Robust::observe`]); `prepare` only reads it
    observed_apart: bool,
}

impl Robust {
    /// The layer for `config` (checked with [`RobustConfig::validate`]).
    pub fn new(config: RobustConfig) -> Result<Self, RobustError> {
        config.validate()?;
        Ok(Self {
            config,
            history: WrenchHistory::new(),
            observer: MomentumObserver::new(config.observer_gain)
                .with_integral(config.observer_integral_gain, config.observer_lead),
            observed_apart: false,
        })
    }

    /// The settings.
    pub fn config(&self) -> &RobustConfig {
        &self.config
    }

    /// The disturbance observer (its stages for the composite function, docs/ROBUST.md).
    pub fn observer(&self) -> &MomentumObserver {
        &self.observer
    }

    /// The time lead of the state the law is given over the tick's time (s): $\tau_a$ with
    /// prediction, 0 without. A front end evaluates the reference at `t + lead`.
    pub fn lead(&self) -> Real {
        if self.config.predict {
            self.config.actuation_delay
        } else {
            0.0
        }
    }

    /// Steps 1–2 of the module doc for the tick at `now` (s): the measurement `measured` of time
    /// `measured_at` (same clock) and the measured tip force (world, N; `None` without a force
    /// sensor). A measurement time that is not finite, or later than `now`, counts as `now`.
    pub fn prepare<const N: usize>(
        &mut self,
        model: &SmqtModel<N>,
        now: Real,
        measured: &ToolState,
        measured_at: Real,
        tip_force_world: Option<Vec3>,
    ) -> RobustOutput {
        let t_m = if measured_at.is_finite() && measured_at <= now {
            measured_at
        } else {
            now
        };
        let tip = known_wrench(model, &measured.attitude, tip_force_world);
        let estimate = if self.config.observer_gain > 0.0 && self.observed_apart {
            self.observer.estimate()
        } else if self.config.observer_gain > 0.0 {
            self.observer
                .update(model, &self.history, measured, t_m, &tip)
        } else {
            ExternalWrench::zero()
        };
        let (predicted, horizon) = if self.config.predict {
            let to = now + self.config.actuation_delay;
            let external = ExternalWrench {
                force_world: estimate.force_world + tip.force_world,
                torque_tool: estimate.torque_tool + tip.torque_tool,
            };
            let x = predictor::predict(
                model,
                &self.history,
                measured,
                t_m,
                to,
                &external,
                self.config.max_step,
            );
            (x, to - t_m)
        } else {
            (*measured, 0.0)
        };
        let compensated = ExternalWrench {
            force_world: clip(&estimate.force_world, self.config.max_force),
            torque_tool: clip(&estimate.torque_tool, self.config.max_torque),
        };
        let unactuated_estimate = match model.actuation().joint_line {
            Some((c, u)) => {
                let f_tool = predicted.attitude.inverse() * estimate.force_world;
                u.dot(&(estimate.torque_tool - c.cross(&f_tool)))
            }
            None => 0.0,
        };
        RobustOutput {
            predicted,
            horizon,
            estimate,
            compensated,
            unactuated_estimate,
        }
    }

    /// Step 4: the wrench of the allocated thrusts (tool frame) of the tick at `now`, acting from
    /// `now + τ_a`.
    pub fn record(&mut self, now: Real, achieved: Wrench) {
        self.history
            .push(now + self.config.actuation_delay, achieved);
    }

    /// The wrench the thrusts really produced at `t` (tool frame), from the quadrotors' measured
    /// attitudes and thrusts ($\Gamma_i = \lambda_iR_0^\top R_ie_3$): acting from `t` on, in place
    /// of the commanded one. A front end that measures it (the simulation's attitude loop, a
    /// flight's vehicle attitudes) gives the observer and the predictor the actuation as it
    /// happened, with the thrust-direction loops' lag, rather than as commanded.
    pub fn record_applied(&mut self, t: Real, applied: Wrench) {
        self.history.push(t, applied);
    }

    /// From now on the front end feeds the observer itself ([`Self::observe`]) and
    /// [`Self::prepare`] only reads its estimate: a front end that knows the applied thrusts
    /// later than the measurements (a flight: the vehicles' attitudes come over their links)
    /// observes a measurement only once the history holds the applied thrusts up to its time.
    pub fn observe_apart(&mut self) {
        self.observed_apart = true;
    }

    /// The observer's update on the measurement `measured` of time `t` (s) with the measured tip
    /// force (world, N; `None` without a sensor), for a front end that observes apart
    /// ([`Self::observe_apart`]); its estimate (zero without the observer).
    pub fn observe<const N: usize>(
        &mut self,
        model: &SmqtModel<N>,
        measured: &ToolState,
        t: Real,
        tip_force_world: Option<Vec3>,
    ) -> ExternalWrench {
        if self.config.observer_gain <= 0.0 {
            return ExternalWrench::zero();
        }
        let tip = known_wrench(model, &measured.attitude, tip_force_world);
        self.observer
            .update(model, &self.history, measured, t, &tip)
    }

    /// The thrusts' wrench measured at `t` (tool frame; the previous measurement at `after`),
    /// in place of the commands recorded for `(after, t]` and before those for later times
    /// ([`WrenchHistory::insert_measured`]): a flight's vehicle attitudes, which arrive after the
    /// commands sent since.
    pub fn record_measured(&mut self, after: Real, t: Real, applied: Wrench) {
        self.history.insert_measured(after, t, applied);
    }

    /// Restarts the observer ([`MomentumObserver::restart`]): the tool is held by a support.
    pub fn restart_observer(&mut self) {
        self.observer.restart();
    }

    /// Whether the law is given an estimate to compensate.
    pub fn estimates(&self) -> bool {
        self.config.observer_gain > 0.0
    }
}

/// The known external wrench of a measured tip force (world, N) at the tool attitude
/// `attitude`: the force at the tip and its moment about the centre of mass; zero without a
/// force sensor.
fn known_wrench<const N: usize>(
    model: &SmqtModel<N>,
    attitude: &Rot3,
    tip_force_world: Option<Vec3>,
) -> ExternalWrench {
    tip_force_world
        .map(|f| ExternalWrench::at_tip(&model.tip(), attitude, &f))
        .unwrap_or_default()
}

/// `v` scaled down to length `max` when longer (the square root only then: an estimate inside
/// its bound, the usual case, costs no square root).
fn clip(v: &Vec3, max: Real) -> Vec3 {
    let n2 = v.norm_squared();
    if n2 > max * max {
        v * (max / crate::math::sqrt(n2))
    } else {
        *v
    }
}
