//! The compile step: a parsed [`Scenario`] becomes, once, a typed and validated [`RunConfig`]
//! (the run-configuration layer, [`crate::config`]).
//!
//! [`Scenario::compile`] (defined beside the preflight it ends with, [`crate::preflight`]) checks
//! every value here (the error names the field, see [`ScenarioError`]), builds the model for the scenario's number of quadrotors (through
//! [`crate::with_quad_count!`]) and returns a [`CompiledScenario`](crate::config::CompiledScenario): one `RunConfig<N>` per
//! supported size. Everything at run time — the plant, sensors, disturbances, controllers,
//! metrics and the recorder's run info — is built from the `RunConfig` alone, in SI units (angles
//! in radians; degrees exist only in the file format).
//!
//! ```
//! use smqt_sim::scenario::{builtin, CompiledScenario};
//! let compiled = builtin("s3qt-pose").unwrap().compile().unwrap();
//! assert_eq!(compiled.quad_count(), 3);
//! let CompiledScenario::N3(c) = &compiled else { panic!() };
//! assert_eq!(c.timing.control_div, 5); // 1000 Hz physics, 200 Hz control
//! assert!((c.bounds.max_tilt - 75f64.to_radians()).abs() < 1e-15);
//! ```

use smqt_core::attitude::{AttitudeParamError, AttitudeParams};
use smqt_core::control::S2qtController;
use smqt_core::tip_force_filter::TipForceFilter;
use smqt_core::trajectory::Trajectory;
use smqt_core::{SmqtModel, ToolState, Vec3};

use super::{attitude_from_deg, steps_per, Scenario, ScenarioError};
use crate::config::{
    check_sizes, controller_error, two_quadrotor_model, AllocatorChoice, AllocatorKind,
    AttitudeConfig, ControllerConfig, ControllerKind, DivergenceBounds, RunConfig, Timing,
};
use crate::disturbance::{Disturbances, Gust, TipForcePulse, Wind};
use crate::sensor::{NoiseStd, SensorConfig};

impl Scenario {
    /// The compile step into the run-configuration layer: every value validated and the
    /// [`RunConfig`] built for `N` quadrotors (an error when the scenario has another number).
    /// The public [`Scenario::compile_n`] (in [`crate::preflight`], next to the runner) adds the
    /// dry run of the first control period.
    pub(crate) fn config_n<const N: usize>(&self) -> Result<RunConfig<N>, ScenarioError> {
        positive_duration(self.duration)?;
        let n = self.quad_count()?;
        self.model.check(n)?;
        let model = self.model.build::<N>()?;
        let kind = self.controller_kind()?;
        check_sizes(kind, self.allocator.kind, n)?;
        let controller = self.controller.resolve(kind, &model)?;
        self.allocator.check(n)?;
        let allocator = AllocatorChoice {
            kind: self.allocator.kind,
            config: self.allocator.config::<N>(),
        };
        allocator
            .config
            .validate()
            .map_err(|e| ScenarioError::from_core(format!("allocator.{}", e.field()), &e))?;
        if self.allocator.kind == AllocatorKind::ClosedForm {
            smqt_core::alloc::closed_form::serves(&model)
                .map_err(|e| ScenarioError::from_core(format!("allocator.{}", e.field()), &e))?;
        }
        let attitude = AttitudeConfig {
            gains: self.attitude.gains(),
            yaw: self.attitude.yaw(),
        };
        for q in &model.params().quadrotors {
            AttitudeParams::for_quadrotor(q, attitude.gains).map_err(|e| match e {
                AttitudeParamError::NonPositive { field, .. } => ScenarioError::from_core(
                    format!("attitude.{}", field.trim_start_matches("gains.")),
                    &e,
                ),
                AttitudeParamError::InertiaNotSpd => ScenarioError::from_core("model", &e),
            })?;
        }
        self.attitude.check()?;
        self.reference.check()?;
        self.initial.check()?;
        self.disturbances.check(self.engine)?;
        self.sensors.check()?;
        self.rates.check(&self.sensors)?;
        self.plant.check()?;
        self.sensors.check_against(&self.plant)?;
        let params = model.params();
        let quad_mass_min = params
            .quadrotors
            .iter()
            .map(|q| q.mass)
            .fold(f64::INFINITY, f64::min);
        self.disturbances.check_against(
            self.plant.max_speed,
            self.rates.dt(),
            quad_mass_min,
            params.tool.mass,
            model.mass_total(),
        )?;
        if let Some(p) = &self.pass {
            p.check()?;
        }

        let reference = self.reference.build();
        let ref0 = reference.sample(0.0);
        let r0 = ref0.attitude * attitude_from_deg(&self.initial.attitude_offset_deg);
        let off = self.initial.tip_offset;
        let tip0 = ref0.tip_position + Vec3::new(off[0], off[1], off[2]);
        let initial_tool = ToolState::at_rest(tip0 - r0 * model.tip(), r0);

        let rates = &self.rates;
        let physics = rates.physics;
        let timing = Timing {
            physics_rate: physics,
            attitude_rate: rates.attitude,
            control_rate: rates.control,
            dt: rates.dt(),
            control_div: steps_per(physics, rates.control, "rates.control")?,
            attitude_div: steps_per(physics, rates.attitude, "rates.attitude")?,
            total_steps: (self.duration * physics).round() as u64,
            log_decimation: u64::from(rates.log_decimation),
        };
        let s = &self.sensors;
        // the oldest sample the controller may get: the latency, plus one sample period
        let oldest = s.latency + 1.0 / s.rate;
        let robust = match self.controller.robust {
            Some(r) if !r.is_off() => {
                // the closed loop records the applied thrusts at the attitude rate
                r.validate_horizon(oldest, 1.0 / rates.control, 1.0 / rates.attitude)
                    .map_err(|e| super::control::robust_error(&e))?;
                Some(r)
            }
            _ => None,
        };
        let sensors = SensorConfig {
            noise: s.noise,
            steps_per_sample: steps_per(physics, s.rate, "sensors.rate")?,
            latency_steps: (s.latency * physics).round().max(0.0) as u64,
            dt: 1.0 / physics,
            mocap_std: NoiseStd {
                position: s.position_std,
                velocity: s.velocity_std,
                attitude: s.attitude_std_deg.to_radians(),
                omega: s.omega_std,
            },
            imu_attitude_std: s.imu_attitude_std_deg.to_radians(),
            gyro_std: s.gyro_std,
            force_std: s.force_std,
        };
        let v3 = |a: &[f64; 3]| Vec3::new(a[0], a[1], a[2]);
        let d = &self.disturbances;
        let disturbances = Disturbances {
            tip_force: d
                .tip_force
                .iter()
                .map(|p| TipForcePulse {
                    start: p.start,
                    ramp: p.ramp,
                    hold: p.hold,
                    force: v3(&p.force),
                })
                .collect(),
            wind: Wind {
                steady: v3(&d.wind.steady),
                gusts: d
                    .wind
                    .gusts
                    .iter()
                    .map(|g| Gust {
                        start: g.start,
                        duration: g.duration,
                        peak: v3(&g.peak),
                    })
                    .collect(),
            },
        };
        let pass = self.pass.map(|p| p.criteria());
        let plant_model = self.mismatch.map(|m| m.plant_model(&model)).transpose()?;
        let config = RunConfig {
            name: self.name.clone(),
            description: self.description.clone(),
            scenario_toml: self.to_toml_string().unwrap_or_default(),
            seed: self.seed,
            duration: self.duration,
            engine: self.engine,
            model,
            controller,
            tip_force_feedforward: self.controller.tip_force_feedforward,
            tip_force_filter: self.controller.tip_force_filter()?,
            robust,
            allocator,
            attitude,
            reference,
            initial_tool,
            plant: self.plant_config(),
            bounds: DivergenceBounds {
                max_tip_error: self.plant.max_tip_error,
                max_tilt: self.plant.max_tilt_deg.to_radians(),
            },
            timing,
            sensors,
            disturbances,
            pass,
            plant_model,
        };
        Ok(config)
    }
}

fn positive_duration(d: f64) -> Result<(), ScenarioError> {
    super::error::positive("duration", d)
}

impl super::ControllerSpec {
    /// The measured tip force's low-pass, checked: τ finite and > 0, and the force used — fed
    /// forward, or the robust observer's known wrench.
    fn tip_force_filter(&self) -> Result<Option<TipForceFilter>, ScenarioError> {
        let Some(tau) = self.tip_force_filter else {
            return Ok(None);
        };
        let observed = self.robust.is_some_and(|r| r.observer_gain > 0.0);
        if !self.tip_force_feedforward && !observed {
            return Err(ScenarioError::new(
                "controller.tip_force_filter",
                "filters the measured tip force, but nothing uses it: \
                 `controller.tip_force_feedforward` is off and there is no observer \
                 (`controller.robust.observer_gain`)",
            ));
        }
        TipForceFilter::new(tau)
            .map(Some)
            .map_err(|e| ScenarioError::new("controller.tip_force_filter", e.to_string()))
    }

    /// The controller of this spec for `kind` on `model`: unset gains from `kind`'s defaults,
    /// the S2QT roll damping from the model when unset. Gains and roll damping are checked by
    /// the controllers' constructors (`smqt_core::control`), whose errors name the field.
    pub fn resolve<const N: usize>(
        &self,
        kind: ControllerKind,
        model: &SmqtModel<N>,
    ) -> Result<ControllerConfig, ScenarioError> {
        let gains = self.gains.resolve(kind.default_gains());
        if self.roll_damping.is_some() && kind != ControllerKind::S2qt {
            return Err(ScenarioError::new(
                "controller.roll_damping",
                "only the s2qt controller has an unactuated roll to damp",
            ));
        }
        let config = match kind {
            ControllerKind::S2qt => {
                let two = two_quadrotor_model(model)?;
                let c = S2qtController::new(two, gains).map_err(|e| controller_error(&e))?;
                let c = match self.roll_damping {
                    Some(k) => c.with_roll_damping(k).map_err(|e| controller_error(&e))?,
                    None => c,
                };
                ControllerConfig::S2qt {
                    gains,
                    roll_damping: c.roll_damping(),
                }
            }
            ControllerKind::S3qt => ControllerConfig::S3qt { gains },
        };
        // Building it checks what the constructor checks (e.g. a fully actuated model for S3QT).
        config.build(model)?;
        Ok(config)
    }
}
