//! Closed-loop tests on the rapier multibody plant with the whole stack (tool controller →
//! allocation → thrust-direction control → mixer → rotors with motor dynamics), sensor noise and
//! latency on (the scenario defaults: 200 Hz motion capture, 5 ms latency, 0.5 mm / 0.1° noise).
//!
//! Run with `cargo test -p smqt --test sim_closed_loop -- --nocapture` to see the figures.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use smqt::sim::metrics::Metrics;
use smqt::sim::plant::PlantKind;
use smqt::sim::record::{AllocStatus, Frame, MemoryRecorder, NoteLevel, RecordError, Recorder};
use smqt::sim::runner::{run_scenario, run_to_memory, Outcome, RunError, RunOptions};
use smqt::sim::scenario::{self, Preset, QuadSpec, Scenario};

fn run(s: &Scenario) -> (smqt::sim::runner::RunResult, Vec<Frame>) {
    match run_to_memory(s) {
        Ok(x) => x,
        Err(e) => panic!("{}: {e}", s.name),
    }
}

fn report(name: &str, r: &smqt::sim::runner::RunResult) {
    println!(
        "--- {name}: {:.1} s simulated in {:.2} s wall ({:.0}x real time)\n{}",
        r.simulated_time,
        r.wall_time.as_secs_f64(),
        r.metrics.real_time_factor.unwrap_or(0.0),
        r.metrics
    );
}

#[test]
fn s2qt_rectangle_fig5() {
    let s = scenario::builtin("s2qt-rectangle").unwrap();
    let (r, frames) = run(&s);
    report("s2qt-rectangle (Fig. 5)", &r);
    let m = &r.metrics;
    assert_eq!(r.outcome, Outcome::Completed);
    assert!(m.tip_rms < 0.01, "tip RMS {} m", m.tip_rms);
    assert!(m.tip_max < 0.05, "tip max {} m", m.tip_max);
    assert!(r.passed(), "{:?}", r.pass_failures);
    // pitch and yaw held at zero: the pointing error stays small
    println!(
        "pointing (pitch/yaw) error max {:.3} deg, rms {:.3} deg",
        m.attitude_max.to_degrees(),
        m.attitude_rms.to_degrees()
    );
    assert!(m.attitude_max.to_degrees() < 3.0);
    // the figures above are those of the recorded frames (what `summary LOG.mcap` reads)
    assert_metrics_are_those_of_the_frames(&frames, s.pass.unwrap().after, m);
}

/// Checks `m` against the recorded frames with `t ≥ after`, recomputed here with plain
/// arithmetic (not through `smqt::sim::metrics`): the frame count and time span, the tip error
/// |y − y_d| from the recorded true tip and reference positions (RMS, max, final), the attitude
/// error angle (RMS, max, final), the smallest cone margin, the largest swing, the frames with
/// a joint outside its cone and the ticks whose allocation was not optimal.
///
/// Tolerances: the tip RMS is computed here from the squared distances s = dx² + dy² + dz²,
/// while `Metrics` squares the distance √s, a term up to 3u off (u = ε/2): the two sums of n
/// positive terms in frame order differ by at most (2n + 1)u relative (recursive summation:
/// (n − 1)u each), their square roots by half that, so n·ε bounds it. Every other figure is
/// compared exactly: a count, a max, a min, the last value, √(dx² + dy² + dz²) (the recorded
/// `tip_error_world` is `y − y_d` of these positions) and Σa² in frame order are the same IEEE
/// operations on the same f64 values as in `Metrics` (a hypot or a compensated sum there would
/// need a tolerance here).
fn assert_metrics_are_those_of_the_frames(frames: &[Frame], after: f64, m: &Metrics) {
    let sel: Vec<&Frame> = frames.iter().filter(|f| f.t >= after).collect();
    assert!(!sel.is_empty(), "no frame at t >= {after} s");
    let (first, last) = (sel[0], sel[sel.len() - 1]);
    assert_eq!(m.frames, sel.len() as u64, "frames");
    assert_eq!(m.t_start, first.t, "t_start");
    assert_eq!(m.t_end, last.t, "t_end");
    let tip_sq = |f: &Frame| -> f64 {
        let d: [f64; 3] =
            std::array::from_fn(|k| f.tip_position_world[k] - f.tip_ref_position_world[k]);
        d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    };
    let n = sel.len() as f64;
    let mut tip_sum = 0.0;
    let mut tip_max: f64 = 0.0;
    let mut att_sum = 0.0;
    let mut att_max: f64 = 0.0;
    let mut cone_min = f64::INFINITY;
    let mut swing_max: f64 = 0.0;
    let (mut outside, mut not_optimal) = (0u64, 0u64);
    for f in &sel {
        let s = tip_sq(f);
        tip_sum += s;
        tip_max = tip_max.max(s.sqrt());
        let a = f.attitude_error_angle;
        att_sum += a * a;
        att_max = att_max.max(a);
        for q in &f.quads {
            cone_min = cone_min.min(q.cone_margin);
            swing_max = swing_max.max(q.swing);
        }
        if f.quads.iter().any(|q| q.cone_margin < 0.0) {
            outside += 1;
        }
        if f.alloc_status != AllocStatus::Optimal {
            not_optimal += 1;
        }
    }
    let tip_rms = (tip_sum / n).sqrt();
    assert!(
        (m.tip_rms - tip_rms).abs() <= n * f64::EPSILON * tip_rms,
        "tip_rms {} vs {tip_rms} from the frames",
        m.tip_rms
    );
    assert_eq!(m.tip_max, tip_max, "tip_max");
    assert_eq!(m.tip_final, tip_sq(last).sqrt(), "tip_final");
    assert_eq!(m.attitude_rms, (att_sum / n).sqrt(), "attitude_rms");
    assert_eq!(m.attitude_max, att_max, "attitude_max");
    assert_eq!(
        m.attitude_final, last.attitude_error_angle,
        "attitude_final"
    );
    assert_eq!(m.cone_margin_min, cone_min, "cone_margin_min");
    assert_eq!(m.swing_max, swing_max, "swing_max");
    assert_eq!(m.cone_excursion_frames, outside, "cone_excursion_frames");
    assert_eq!(m.infeasible_ticks, not_optimal, "infeasible_ticks");
    println!(
        "metrics = the {} frames at t = {:.3}..{:.3} s, recomputed (tip RMS {:.4} mm, max {:.4} mm)",
        sel.len(),
        first.t,
        last.t,
        tip_rms * 1e3,
        tip_max * 1e3
    );
}

/// Fig. 5 on the paper's prototype geometry (centre of mass 5 cm below the joint line), rapier,
/// noise on. Theorem 1's law alone (roll damping 0) lets the unactuated roll pendulum grow until
/// the tool tips over; with the default roll damping through the lateral force
/// (`smqt_core::control::s2qt`) the run completes and meets the figures.
#[test]
fn s2qt_rectangle_fig5_on_the_prototype_geometry_needs_roll_damping() {
    let mut s = scenario::builtin("s2qt-rectangle").unwrap();
    s.model.preset = Some(Preset::S2qtPrototype);
    let (r, _) = run(&s);
    report("s2qt-rectangle on s2qt-prototype, default roll damping", &r);
    let m = &r.metrics;
    assert_eq!(r.outcome, Outcome::Completed);
    assert!(m.tip_rms < 0.01, "tip RMS {} m", m.tip_rms);
    assert!(m.tip_max < 0.05, "tip max {} m", m.tip_max);

    // without it the roll swings up: the tool tips over (with the gains of
    // scenarios/s2qt-rectangle.toml, at ≈ 8 s) or, with these, the tip misses Fig. 5's figures
    s.controller.roll_damping = Some(0.0);
    match run_scenario(&s, &mut MemoryRecorder::new(), &RunOptions::default()) {
        Err(RunError::Diverged { time, what }) => {
            println!("without roll damping: diverged at t = {time:.2} s: {what}");
        }
        Ok(r) => {
            let m = &r.metrics;
            println!(
                "without roll damping: tip RMS {:.1} mm, max {:.1} mm, tool tilt max {:.2} deg, {} infeasible allocations",
                m.tip_rms * 1e3,
                m.tip_max * 1e3,
                m.tool_tilt_max.to_degrees(),
                m.infeasible_ticks
            );
            assert!(m.tip_rms > 0.01, "tip RMS {} m", m.tip_rms);
        }
        Err(e) => panic!("{e}"),
    }
}

/// Mean tip displacement (world) over frames with `t` in `[a, b]`, relative to the reference.
fn mean_error(frames: &[Frame], a: f64, b: f64) -> [f64; 3] {
    let sel: Vec<&Frame> = frames.iter().filter(|f| f.t >= a && f.t <= b).collect();
    let n = sel.len() as f64;
    let mut out = [0.0; 3];
    for f in sel {
        for (o, e) in out.iter_mut().zip(f.tip_error_world.iter()) {
            *o += e / n;
        }
    }
    out
}

/// The Fig. 6 compliance of each tip-force pulse of `s` (mean displacement along the force over
/// the last 2 s of its hold, per newton), printed, with the law's at-rest figure
/// 1/(k_e + k_x k_y) (the reference: the impedance of eq. (R1) at equilibrium).
fn compliances(s: &Scenario, frames: &[Frame]) -> (f64, Vec<f64>) {
    let gains = s
        .controller
        .gains
        .resolve(scenario::ControllerKind::S2qt.default_gains());
    let law = 1.0 / (gains.k_e + gains.k_x * gains.k_y);
    println!("impedance law at rest predicts 1/(k_e + k_x k_y) = {law:.4} m/N");
    let mut out = Vec::new();
    for (axis, pulse) in ["N", "E", "D"].iter().zip(&s.disturbances.tip_force) {
        let k = pulse.force.iter().position(|f| *f != 0.0).unwrap();
        let f = pulse.force[k];
        // the last 2 s of the hold: steady state
        let hold_end = pulse.start + pulse.ramp + pulse.hold;
        let e = mean_error(frames, hold_end - 2.0, hold_end);
        let c = e[k] / f;
        println!(
            "tip force {f} N along {axis}: steady displacement {:+.2} mm along {axis} (cross {:+.2}/{:+.2}/{:+.2} mm) -> compliance {:.4} m/N",
            e[k] * 1e3,
            e[0] * 1e3,
            e[1] * 1e3,
            e[2] * 1e3,
            c
        );
        out.push(c);
    }
    (law, out)
}

/// Issue #22's bound on the Fig. 6 compliance: the law's figure ± 5 % (measured 0.0435–0.0438
/// against 0.0435, i.e. within 0.7 %, with the paper's law).
const COMPLIANCE_TOLERANCE: f64 = 0.05;

#[test]
fn s2qt_impedance_fig6() {
    let s = scenario::builtin("s2qt-impedance").unwrap();
    let (r, frames) = run(&s);
    report("s2qt-impedance (Fig. 6)", &r);
    assert_eq!(r.outcome, Outcome::Completed);
    let m = &r.metrics;
    assert!(
        m.cone_margin_min > 0.0,
        "a joint left its cone: margin {} deg",
        m.cone_margin_min.to_degrees()
    );
    assert!(r.excursions.is_empty(), "{:?}", r.excursions);
    let (law, cs) = compliances(&s, &frames);
    for c in cs {
        assert!(
            (c / law - 1.0).abs() <= COMPLIANCE_TOLERANCE,
            "compliance {c} m/N vs {law}"
        );
    }
    // back at the reference after the last pulse
    let last = frames.last().unwrap();
    assert!(last.tip_error_norm() < 0.02, "{}", last.tip_error_norm());
}

/// The robust layer keeps the wanted compliance (docs/ROBUST.md, "The impedance scenario"): with
/// the prediction and the observer (K_o = 5 1/s), the measured tip force is the observer's known
/// input, so the law still yields to it with 1/(k_e + k_x k_y) ± 5 %. The observer's estimate of
/// everything else (none here) is what it cancels.
/// The same holds with the second-order observer of the gust rows (K₁ = 40 1/s, K₂ = 400 1/s²,
/// lead 30 ms), and with either when the known tip force is low-passed first
/// (`controller.tip_force_filter = 0.5` s, docs/ROBUST.md "The known wrench": the compliance is
/// a static figure, which a filter of unit DC gain keeps), and with the one setting
/// ([`one_robust_setting`]).
#[test]
fn s2qt_impedance_fig6_compliance_with_the_robust_layer() {
    let first = smqt::core::robust::RobustConfig {
        predict: true,
        observer_gain: 5.0,
        ..Default::default()
    };
    let second = smqt::core::robust::RobustConfig {
        observer_gain: 40.0,
        observer_integral_gain: 400.0,
        observer_lead: 0.03,
        ..first
    };
    let one = one_robust_config();
    let cases = [
        ("K_o 5", first, None),
        ("second order", second, None),
        ("K_o 5, known force filtered 0.5 s", first, Some(0.5)),
        (
            "second order, known force filtered 0.5 s",
            second,
            Some(0.5),
        ),
        ("the one setting", one, Some(ONE_TIP_FORCE_FILTER)),
    ];
    for (name, config, filter) in cases {
        let mut s = scenario::builtin("s2qt-impedance").unwrap();
        s.controller.robust = Some(config);
        s.controller.tip_force_filter = filter;
        let (r, frames) = run(&s);
        report(
            &format!("s2qt-impedance (Fig. 6), robust layer, {name}"),
            &r,
        );
        assert_eq!(r.outcome, Outcome::Completed);
        let (law, cs) = compliances(&s, &frames);
        for c in cs {
            assert!(
                (c / law - 1.0).abs() <= COMPLIANCE_TOLERANCE,
                "{name}: compliance {c} m/N vs {law}"
            );
        }
    }
}

/// The robust layer of the one setting of docs/ROBUST.md ("One setting for every goal"):
/// prediction and the second-order observer K₁ = 15 1/s, K₂ = 400 1/s², lead 30 ms.
fn one_robust_config() -> smqt::core::robust::RobustConfig {
    smqt::core::robust::RobustConfig {
        predict: true,
        observer_gain: 15.0,
        observer_integral_gain: 400.0,
        observer_lead: 0.03,
        ..Default::default()
    }
}

/// The one setting's tip-force filter (s): the known tip force low-passed over 0.5 s.
const ONE_TIP_FORCE_FILTER: f64 = 0.5;

/// `s` with the one setting: [`one_robust_config`] and [`ONE_TIP_FORCE_FILTER`].
fn one_robust_setting(s: &mut Scenario) {
    s.controller.robust = Some(one_robust_config());
    s.controller.tip_force_filter = Some(ONE_TIP_FORCE_FILTER);
}

/// Issue #22's latency goal with the one robust setting: the Fig. 5 rectangle, the paper's gains,
/// tip RMS ≤ 2 mm at 30 ms of sensor latency and ≤ 5 mm at 50 ms (measured 1.67 / 2.07 mm).
/// The observer's history holds the thrusts the rotors produce (the motors' first-order lag,
/// `smqt_core::motor::ThrustLag`): with the mixer's commands there instead, the observer took
/// the 20-ms motor lag for a vertical disturbance, and the loop it closed through the latency
/// grew a 3 Hz vertical oscillation (the same run diverged at t = 4.2 s).
#[test]
fn s2qt_rectangle_fig5_holds_30_and_50_ms_with_the_one_robust_setting() {
    for (latency, bound) in [(0.03, 0.002), (0.05, 0.005)] {
        let mut s = scenario::builtin("s2qt-rectangle").unwrap();
        s.sensors.latency = latency;
        one_robust_setting(&mut s);
        let (r, _) = run(&s);
        report(
            &format!("s2qt-rectangle, latency {latency} s, one robust setting"),
            &r,
        );
        assert_eq!(r.outcome, Outcome::Completed);
        assert!(
            r.metrics.tip_rms <= bound,
            "latency {latency} s: tip RMS {} m > {bound} m",
            r.metrics.tip_rms
        );
    }
}

#[test]
fn s3qt_pose_fig7() {
    let s = scenario::builtin("s3qt-pose").unwrap();
    let (r, frames) = run(&s);
    report("s3qt-pose (Fig. 7), t >= 22 s", &r);
    assert_eq!(r.outcome, Outcome::Completed);
    let m = &r.metrics;
    assert!(
        m.tip_max < 0.01,
        "tip error {} m after convergence",
        m.tip_max
    );
    assert!(
        m.attitude_max.to_degrees() < 1.0,
        "attitude error {} deg after convergence",
        m.attitude_max.to_degrees()
    );
    assert!(r.passed(), "{:?}", r.pass_failures);
    // README's "after convergence" figures are those of the frames from t = 22 s on
    let after = s.pass.unwrap().after;
    assert_eq!(after, 22.0);
    assert_metrics_are_those_of_the_frames(&frames, after, m);
    // the whole run, including the transients of the two pose changes (the same frames)
    let all = Metrics::from_frames(&frames, 0.0);
    println!(
        "whole run: tip max {:.1} mm, attitude max {:.2} deg, min cone margin {:.1} deg, swing max {:.1} deg",
        all.tip_max * 1e3,
        all.attitude_max.to_degrees(),
        all.cone_margin_min.to_degrees(),
        all.swing_max.to_degrees()
    );
}

#[test]
fn lateral_gust_tool_attitude_stays_while_quadrotors_tilt() {
    for name in ["s2qt-gust", "s3qt-gust"] {
        let s = scenario::builtin(name).unwrap();
        let (r, frames) = run(&s);
        report(name, &r);
        let m = &r.metrics;
        let calm = Metrics::from_frames(
            &frames
                .iter()
                .filter(|f| f.t < 3.0)
                .cloned()
                .collect::<Vec<_>>(),
            0.0,
        );
        println!(
            "{name}: gust 6 m/s East on the quadrotors: quadrotor tilt max {:.2} deg (calm {:.2} deg), \
             tool rotation from reference max {:.2} deg (calm {:.2} deg), tool tilt max {:.2} deg, tip max {:.1} mm",
            m.quad_tilt_max.to_degrees(),
            calm.quad_tilt_max.to_degrees(),
            m.rotation_from_reference_max.to_degrees(),
            calm.rotation_from_reference_max.to_degrees(),
            m.tool_tilt_max.to_degrees(),
            m.tip_max * 1e3
        );
        assert_eq!(r.outcome, Outcome::Completed);
        assert!(
            m.quad_tilt_max.to_degrees() > 3.0,
            "the gust should tilt the quadrotors"
        );
        assert!(
            m.tool_tilt_max < 0.5 * m.quad_tilt_max,
            "tool tilt {} deg vs quadrotor tilt {} deg",
            m.tool_tilt_max.to_degrees(),
            m.quad_tilt_max.to_degrees()
        );
        assert!(m.tool_tilt_max.to_degrees() < 3.0);
    }
}

fn short(name: &str, seed: u64, duration: f64) -> Scenario {
    let mut s = scenario::builtin(name).unwrap();
    s.seed = seed;
    s.duration = duration;
    s.pass = None;
    s
}

#[test]
fn same_seed_is_bit_identical_and_a_different_seed_is_not() {
    for (name, engine) in [
        ("s2qt-rectangle", PlantKind::Rapier),
        ("s3qt-gust", PlantKind::Reduced),
    ] {
        let mut a = short(name, 11, 4.0);
        a.engine = engine;
        let (_, fa) = run(&a);
        let (_, fb) = run(&a);
        assert_eq!(fa.len(), fb.len());
        assert!(!fa.is_empty());
        for (x, y) in fa.iter().zip(&fb) {
            assert!(
                x.deterministic_eq(y),
                "{name}: frames differ at t = {}",
                x.t
            );
        }
        let mut c = a.clone();
        c.seed = 12;
        let (_, fc) = run(&c);
        let differs = fa.iter().zip(&fc).any(|(x, y)| !x.deterministic_eq(y));
        assert!(differs, "{name}: a different seed gave the same series");
        println!(
            "determinism {name} on {engine:?}: {} frames identical; seed 12 differs",
            fa.len()
        );
    }
}

#[test]
fn bad_scenario_values_name_the_field() {
    let base = scenario::builtin("s3qt-pose").unwrap();
    type Edit = Box<dyn Fn(&mut Scenario)>;
    let cases: Vec<(Edit, &str)> = vec![
        (Box::new(|s| s.rates.physics = -1000.0), "rates.physics"),
        (Box::new(|s| s.rates.control = -5.0), "rates.control"),
        (Box::new(|s| s.rates.physics = 100.0), "rates.physics"),
        (Box::new(|s| s.rates.control = 300.0), "rates.control"),
        (Box::new(|s| s.rates.attitude = f64::NAN), "rates.attitude"),
        (Box::new(|s| s.duration = 0.0), "duration"),
        (Box::new(|s| s.duration = -3.0), "duration"),
        (
            Box::new(|s| s.sensors.position_std = f64::NAN),
            "sensors.position_std",
        ),
        (Box::new(|s| s.sensors.latency = -0.01), "sensors.latency"),
        (
            Box::new(|s| {
                s.model.quadrotor = Some(QuadSpec {
                    rotor_thrust_max: Some(f64::NAN),
                    ..QuadSpec::default()
                })
            }),
            "model.quadrotor.rotor_thrust_max", // the key the file sets (issue #11 item 6)
        ),
        (
            Box::new(|s| s.controller.gains.k_r = Some(0.0)),
            "controller.gains.k_r",
        ),
    ];
    for (edit, path) in cases {
        let mut s = base.clone();
        edit(&mut s);
        let e = s.validate().unwrap_err();
        assert_eq!(e.path, path, "{e}");
        // and the runner refuses it with the same error, finishing nothing
        let mut rec = MemoryRecorder::new();
        match run_scenario(&s, &mut rec, &RunOptions::default()) {
            Err(RunError::Scenario(e2)) => assert_eq!(e2.path, path),
            other => panic!("expected a scenario error for {path}, got {other:?}"),
        }
        println!("rejected: {e}");
    }
    // from TOML text (NaN is a TOML literal)
    let text = base
        .to_toml_string()
        .unwrap()
        .replace("physics = 1000.0", "physics = nan");
    let e = Scenario::from_toml_str(&text).unwrap_err();
    assert_eq!(e.path, "rates.physics", "{e}");
}

#[test]
fn diverging_run_stops_with_an_error() {
    // The true tool 20 times the controller's model (7 kg against 40 N of thrust; preflight
    // checks the model, which can hover): the system falls and the runner stops it.
    let mut s = short("s2qt-rectangle", 1, 10.0);
    s.mismatch = Some(scenario::MismatchSpec {
        tool_mass_scale: 20.0,
        ..Default::default()
    });
    let mut rec = MemoryRecorder::new();
    let r = run_scenario(&s, &mut rec, &RunOptions::default());
    match r {
        Err(RunError::Diverged { time, what }) => {
            println!("diverged at t = {time:.3} s: {what}");
            assert!(time < 10.0);
        }
        other => panic!("expected divergence, got {other:?}"),
    }
    assert!(
        rec.finished,
        "the recorder must be finished after a failed run"
    );
    assert!(rec.notes.iter().any(|n| n.level == NoteLevel::Error));
}

/// Raises the stop flag after `after` frames.
struct StopAfter {
    inner: MemoryRecorder,
    flag: Arc<AtomicBool>,
    after: usize,
}

impl Recorder for StopAfter {
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        self.inner.record(frame)?;
        if self.inner.frames.len() >= self.after {
            self.flag.store(true, Ordering::Relaxed);
        }
        Ok(())
    }
    fn note(&mut self, t: f64, level: NoteLevel, message: &str) -> Result<(), RecordError> {
        self.inner.note(t, level, message)
    }
    fn finish(&mut self) -> Result<(), RecordError> {
        self.inner.finish()
    }
}

#[test]
fn stop_flag_ends_the_run_cleanly() {
    let s = short("s3qt-gust", 1, 10.0);
    let flag = Arc::new(AtomicBool::new(false));
    let mut rec = StopAfter {
        inner: MemoryRecorder::new(),
        flag: flag.clone(),
        after: 50,
    };
    let opts = RunOptions {
        stop: Some(flag.clone()),
    };
    let r = run_scenario(&s, &mut rec, &opts).unwrap();
    assert_eq!(r.outcome, Outcome::Cancelled);
    assert_eq!(rec.inner.frames.len(), 50);
    assert!(rec.inner.finished);
    assert!(r.simulated_time < 1.0);
}
