//! The SITL's physics: the scenario's [`ClosedLoop`] stepped with each vehicle's demand.
//!
//! ## From a setpoint to $\Gamma_i$
//! A vehicle tracking the setpoint $(q, u)$ makes the smqt thrust vector (world NED, N; see
//! [`super::frames`])
//! $$ f_i = T_i(u)\,R(q)\,e_3, $$
//! with $T_i$ the vehicle's thrust curve ([`vehicle_thrust_curve`]: the scenario's rotor model,
//! four rotors' maximum thrust, the exponent of its motors: a PX4 with `THR_MDL_FAC` = 0). The
//! closed loop's onboard attitude stack (smqt-core's thrust-direction control and mixer — the
//! vehicle's "onboard attitude loop") turns the quadrotor so that
//! $R_i e_3 \parallel \hat R_0\Gamma_i$ with $\lambda_i = |\Gamma_i|$, where $\hat R_0$ is the
//! **measured** tool attitude of the motion-capture sample that its attitude tick reads
//! ([`ClosedLoop`]'s `attitude_tick(&measured.tool.attitude, …)`). So the thrusts given to the
//! loop are
//! $$ \Gamma_i = \hat R_0^\top f_i, $$
//! with $\hat R_0$ the sample [`ClosedLoop::measured`] holds before the period: the sample the
//! period's first physics step (and its first attitude tick) reads, so $\hat R_0\Gamma_i = f_i$
//! exactly there. A later attitude tick of the same period may read a newer mocap sample (one at
//! most per mocap period); it then tracks $\hat R_0'\hat R_0^\top f_i$, off by the tool's rotation
//! over one mocap period (about $|\omega_0|/f_{mocap}$: 1e-3 rad at 0.2 rad/s and 200 Hz).
//!
//! **Yaw.** The onboard loop takes its heading from the scenario's `[attitude] yaw` policy, not
//! from the setpoint: the setpoint's thrust axis and thrust are tracked, its yaw about that axis
//! is not (a rotating thrust generator's yaw does not act on the tool).
//!
//! ## Phases
//! - **Held** (start): the tool sits in the scenario's initial pose, as on a stand: the plant is
//!   not stepped. It is released when every vehicle is armed and tracks a setpoint (PX4
//!   offboard, ArduCopter GUIDED_NOGPS) *and* their thrusts lift the tool: the upward sum of
//!   the demanded thrust vectors reaches [`LIFT_FRACTION`] of the weight (a vehicle that ramps
//!   its thrust up from idle stays on the stand until then).
//! - **Flying**: every control period the loop steps once with $\Gamma_i$ of each vehicle's
//!   demand: tracking ($f_i$ above), landing ([`land_thrust`]: level attitude, a vertical-speed
//!   loop), idle ($\Gamma_i = 0$: no thrust).
//! - **Landed**: the tool tip reached the ground plane $z = z_g$ (NED, [`SitlPlant::ground_z`]:
//!   `ground_depth` below the initial tip, default 1 m): the plant stops (on the ground) and every
//!   landing vehicle disarms. Final: restart the SITL to fly again.
//! - **Crashed**: the loop failed (a runaway state, NaN): the plant stops, the reason is kept.
//!
//! The scenario's divergence bounds compare the tip with the *scenario's* reference; the ground
//! flies its own, so the SITL widens them (`max_tip_error` ≥ [`SITL_MAX_TIP_ERROR`],
//! `max_tilt_deg` ≥ [`SITL_MAX_TILT_DEG`]); the plant's runaway limits stay.

use smqt_core::model::QuadrotorParams;
use smqt_core::{Rot3, Vec3};
use smqt_sim::closed_loop::{ClosedLoop, RunError, ToolCommand};
use smqt_sim::record::{Frame, Recorder};
use smqt_sim::scenario::{RunConfig, Scenario};
use smqt_sim::sensor::MocapSample;

use super::frames::{rot_from_q_ned_frd, thrust_vector_ned};
use super::px4_rules::Demand;
use crate::thrust_curve::{CurveError, ThrustCurve};

/// The SITL's floor under the scenario's `plant.max_tip_error` (m).
pub const SITL_MAX_TIP_ERROR: f64 = 50.0;
/// The SITL's floor under the scenario's `plant.max_tilt_deg` (degrees).
pub const SITL_MAX_TILT_DEG: f64 = 89.0;
/// Default depth of the ground plane below the initial tool tip (m).
pub const DEFAULT_GROUND_DEPTH: f64 = 1.0;
/// Default exponent of a SITL vehicle's command → thrust curve (0: linear).
pub const DEFAULT_THRUST_EXPO: f64 = 0.0;
/// The share of the weight the demanded thrusts must carry before the stand lets the tool go:
/// 0.95 — at exactly 1 the controller's hover thrust could fall short by rounding and never
/// lift; the 5 % it lacks makes a sink of at most 0.05 g until the tool's controller adds it.
pub const LIFT_FRACTION: f64 = 0.95;
/// Gain of the land descent's vertical-speed loop (1/s).
pub const LAND_SPEED_GAIN: f64 = 3.0;

/// The thrust curve of a SITL vehicle: $T(u) = T_{\max}((1-e)u + e u^2)$ with
/// $T_{\max} = 4 f_{\max}$ (the scenario's `rotor_thrust_max` of four rotors) and $e$ = `expo`
/// (the motors' exponent of a PX4 with `THR_MDL_FAC` = 0). The ground side must build its curve
/// with this same function (and the same `expo`) to fly a SITL vehicle.
pub fn vehicle_thrust_curve(quad: &QuadrotorParams, expo: f64) -> Result<ThrustCurve, CurveError> {
    ThrustCurve::expo(quad.thrust_max(), expo)
}

/// The scenario as the SITL compiles it: divergence bounds widened (see the module doc).
pub fn sitl_scenario(mut s: Scenario) -> Scenario {
    s.plant.max_tip_error = s.plant.max_tip_error.max(SITL_MAX_TIP_ERROR);
    s.plant.max_tilt_deg = s.plant.max_tilt_deg.max(SITL_MAX_TILT_DEG);
    s
}

/// The landing vehicle's thrust (N): its hover share $\lambda_{h,i}$ corrected by a
/// vertical-speed loop towards the land speed $v_l$ (NED, down positive):
/// $T = \lambda_{h,i}\,\mathrm{clamp}(1 - k (v_l - v_z)/g,\ 0.5,\ 1.5)$, $k$ =
/// [`LAND_SPEED_GAIN`]; the vehicle's own vertical velocity $v_z$ (its estimator's, here the true
/// one). Direction: level ($f_i = T e_3$).
pub fn land_thrust(hover_share_n: f64, v_z: f64, land_speed: f64, g: f64) -> f64 {
    let scale = 1.0 - LAND_SPEED_GAIN * (land_speed - v_z) / g;
    hover_share_n * scale.clamp(0.5, 1.5)
}

/// Where the plant is.
#[derive(Clone, Debug, PartialEq)]
pub enum Phase {
    /// On its stand, waiting for every vehicle to be armed in offboard.
    Held,
    /// Stepped every control period.
    Flying,
    /// On the ground (final).
    Landed,
    /// The loop failed (final): the reason.
    Crashed(String),
}

/// What one period did.
#[derive(Clone, Debug, PartialEq)]
pub enum StepEvent {
    /// Nothing new.
    None,
    /// Released from the stand.
    Released,
    /// The tip touched the ground plane.
    Touchdown,
    /// The loop failed.
    Crashed(String),
}

/// The scenario's closed loop as a SITL plant of N vehicles.
pub struct SitlPlant<const N: usize> {
    lp: ClosedLoop<N>,
    curves: [ThrustCurve; N],
    hover_share: [f64; N],
    ground_z: f64,
    land_speed: f64,
    phase: Phase,
    last_frame: Option<Frame>,
}

impl<const N: usize> SitlPlant<N> {
    /// Builds the plant of `config` (compiled from [`sitl_scenario`]); vehicles' curves with
    /// exponent `expo`; ground plane `ground_depth` (m) below the initial tip; `land_speed` (m/s).
    pub fn new(
        config: RunConfig<N>,
        expo: f64,
        ground_depth: f64,
        land_speed: f64,
    ) -> Result<Self, String> {
        let model = config.model;
        let mut curves = [ThrustCurve::expo(1.0, 0.0).map_err(|e| e.to_string())?; N];
        for (c, q) in curves.iter_mut().zip(model.params().quadrotors.iter()) {
            *c = vehicle_thrust_curve(q, expo).map_err(|e| e.to_string())?;
        }
        let hover_share = smqt_sim::plant::hover_thrusts(&model);
        let lp = ClosedLoop::new(config)
            .map_err(|e| e.to_string())?
            .without_end();
        let tip0 = lp.plant().state().tool.tip_position(&model.tip());
        Ok(Self {
            lp,
            curves,
            hover_share,
            ground_z: tip0.z + ground_depth,
            land_speed,
            phase: Phase::Held,
            last_frame: None,
        })
    }

    /// The closed loop (state, model, config).
    pub fn closed_loop(&self) -> &ClosedLoop<N> {
        &self.lp
    }
    /// The phase.
    pub fn phase(&self) -> &Phase {
        &self.phase
    }
    /// In the air (released, not landed or crashed)?
    pub fn flying(&self) -> bool {
        self.phase == Phase::Flying
    }
    /// The ground plane's z (NED, m).
    pub fn ground_z(&self) -> f64 {
        self.ground_z
    }
    /// Vehicle `i`'s thrust curve.
    pub fn curve(&self, i: usize) -> Option<&ThrustCurve> {
        self.curves.get(i)
    }
    /// The hover shares $\lambda_{h,i}$ (N).
    pub fn hover_share(&self) -> &[f64; N] {
        &self.hover_share
    }
    /// The latest motion-capture sample.
    pub fn measured(&self) -> Option<&MocapSample<N>> {
        self.lp.measured()
    }
    /// The frame of the last flown period.
    pub fn last_frame(&self) -> Option<&Frame> {
        self.last_frame.as_ref()
    }

    /// $\Gamma_i = \hat R_0^\top f_i$ of the vehicles' demands (tool frame, N).
    pub fn gammas(&self, demands: &[Demand; N]) -> [Vec3; N] {
        let r0 = self
            .lp
            .measured()
            .map_or_else(Rot3::identity, |m| m.tool.attitude);
        let state = self.lp.plant().state();
        let g = self.lp.model().gravity();
        let mut gammas = [Vec3::zeros(); N];
        for (i, (gamma, d)) in gammas.iter_mut().zip(demands.iter()).enumerate() {
            let f = match d {
                Demand::Idle => Vec3::zeros(),
                Demand::Track(sp) => match rot_from_q_ned_frd(&sp.q) {
                    Some(r) => thrust_vector_ned(&r, self.curves[i].thrust_n(sp.thrust as f64)),
                    None => Vec3::zeros(),
                },
                Demand::Land => {
                    let v_z = state.quadrotors[i].velocity.z;
                    let t = land_thrust(self.hover_share[i], v_z, self.land_speed, g);
                    thrust_vector_ned(&Rot3::identity(), t)
                }
            };
            *gamma = r0.inverse() * f;
        }
        gammas
    }

    /// Whether the demanded thrusts carry [`LIFT_FRACTION`] of the weight:
    /// $\sum_i (\hat R_0\Gamma_i)_z \ge$ `LIFT_FRACTION` $m g$ ($m$ the whole system's mass;
    /// smqt's $\Gamma_i = \lambda_i R_0^\top R_i e_3$ points along body $+z$, the rotors' force on
    /// the body is $-\Gamma_i$: a positive world $z$ component of $R_0\Gamma_i$ carries weight).
    fn lifts(&self, demands: &[Demand; N]) -> bool {
        let r0 = self
            .lp
            .measured()
            .map_or_else(Rot3::identity, |m| m.tool.attitude);
        let up: f64 = self.gammas(demands).iter().map(|g| (r0 * g).z).sum();
        let model = self.lp.model();
        up >= LIFT_FRACTION * model.mass_total() * model.gravity()
    }

    /// One control period with the vehicles' demands: releases the plant when every vehicle
    /// tracks, steps it while flying, detects touchdown and failure.
    pub fn step(&mut self, demands: &[Demand; N], recorder: &mut dyn Recorder) -> StepEvent {
        let mut event = StepEvent::None;
        if self.phase == Phase::Held {
            if demands.iter().all(|d| matches!(d, Demand::Track(_))) && self.lifts(demands) {
                self.phase = Phase::Flying;
                event = StepEvent::Released;
            } else {
                return StepEvent::None;
            }
        }
        if self.phase != Phase::Flying {
            return event;
        }
        let gammas = self.gammas(demands);
        match self.lp.step(ToolCommand::Gammas(gammas), recorder) {
            Ok(f) => self.last_frame = Some(f),
            Err(e) => {
                let why = describe(&e);
                self.phase = Phase::Crashed(why.clone());
                return StepEvent::Crashed(why);
            }
        }
        let tip = self
            .lp
            .plant()
            .state()
            .tool
            .tip_position(&self.lp.model().tip());
        if tip.z >= self.ground_z {
            self.phase = Phase::Landed;
            return StepEvent::Touchdown;
        }
        event
    }
}

fn describe(e: &RunError) -> String {
    e.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The land loop: at the land speed the thrust is the hover share; slower → less thrust.
    #[test]
    fn land_thrust_is_a_speed_loop() {
        assert_eq!(land_thrust(10.0, 0.7, 0.7, 9.81), 10.0);
        assert!(land_thrust(10.0, 0.0, 0.7, 9.81) < 10.0);
        assert!(land_thrust(10.0, 2.0, 0.7, 9.81) > 10.0);
        assert_eq!(land_thrust(10.0, -100.0, 0.7, 9.81), 5.0);
    }
}
