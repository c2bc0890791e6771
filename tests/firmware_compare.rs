//! smqt-core on the flight controller against smqt-core on the host (firmware/README.md).
//!
//! The firmware (`firmware/cortex-m7`, built for `thumbv7em-none-eabihf`, run under QEMU on a
//! Cortex-M7 and on a Cortex-M4F) runs the S3QT and the S2QT tick over the recorded states of
//! `firmware/cortex-m7/src/states.rs` and prints every command as `f64` bit patterns. This test
//! runs the *same* tick code (`ticks.rs` is included from the firmware) in this host build of
//! smqt-core over the same states, in the same order (the real-time allocator warm-starts from
//! the previous tick), and compares:
//! - with the QEMU output files named in `SMQT_FIRMWARE_OUTPUT` (`:`-separated; what
//!   `scripts/firmware.sh` passes after its QEMU runs), or else
//! - with the committed Cortex-M7 output `firmware/cortex-m7/expected/m7.txt`.
//!
//! Every value must agree to 1e-12 (relative to max(1, |value|)), status and iteration counts
//! exactly; the test prints how many values are bit-identical and where they are not.
//!
//! `cargo test -p smqt --test firmware_compare -- --ignored record_states` rewrites `states.rs`
//! from the built-in scenarios (host simulation).

#[allow(dead_code)]
#[path = "../firmware/cortex-m7/src/ticks.rs"]
mod ticks;

#[allow(clippy::all, clippy::pedantic)]
#[path = "../firmware/cortex-m7/src/states.rs"]
mod states;

use std::path::{Path, PathBuf};

use ticks::{output_len, TickInput, ROBUST_EXTRA};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Command rows per tick kind, in the firmware's output order: `s3qt`, `s2qt` (the paper's
/// laws), `r3qt`, `r2qt` (the robust ticks, `ticks::RobustTick`).
const KINDS: [(&str, usize); 4] = [("s3qt", 3), ("s2qt", 2), ("r3qt", 3), ("r2qt", 2)];

/// Rows of each of [`KINDS`].
type Rows = [Vec<Vec<f64>>; 4];

/// The host's command rows, in the order of [`KINDS`].
fn host_rows() -> Rows {
    fn row(len: usize, write: impl FnOnce(&mut [f64]) -> usize) -> Vec<f64> {
        let mut out = vec![0.0; len];
        let n = write(&mut out);
        assert_eq!(n, len);
        out
    }
    let mut s3 = ticks::s3qt_tick(&states::S3QT_CONFIG).expect("S3QT tick");
    let mut s2 = ticks::s2qt_tick(&states::S2QT_CONFIG).expect("S2QT tick");
    let mut r3 = ticks::robust_s3qt_tick(&states::S3QT_CONFIG, states::S3QT_SPACING)
        .expect("robust S3QT tick");
    let mut r2 = ticks::robust_s2qt_tick(&states::S2QT_CONFIG, states::S2QT_SPACING)
        .expect("robust S2QT tick");
    let a = states::S3QT
        .iter()
        .map(|r| {
            row(output_len(3), |o| {
                s3.run(&TickInput::<3>::from_row(r)).write_row(o)
            })
        })
        .collect();
    let b = states::S2QT
        .iter()
        .map(|r| {
            row(output_len(2), |o| {
                s2.run(&TickInput::<2>::from_row(r)).write_row(o)
            })
        })
        .collect();
    let c = (0u32..)
        .zip(states::S3QT.iter())
        .map(|(k, r)| {
            let cmd = r3.run(k, &TickInput::<3>::from_row(r));
            row(output_len(3) + ROBUST_EXTRA, |o| cmd.write_row(o))
        })
        .collect();
    let d = (0u32..)
        .zip(states::S2QT.iter())
        .map(|(k, r)| {
            let cmd = r2.run(k, &TickInput::<2>::from_row(r));
            row(output_len(2) + ROBUST_EXTRA, |o| cmd.write_row(o))
        })
        .collect();
    [a, b, c, d]
}

/// The firmware's rows (in the order of [`KINDS`]) from its output.
fn firmware_rows(text: &str) -> Rows {
    let mut rows: Rows = Default::default();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        let Some(kind) = it
            .next()
            .and_then(|w| KINDS.iter().position(|(k, _)| *k == w))
        else {
            continue;
        };
        let dst = &mut rows[kind];
        let k: usize = it.next().and_then(|s| s.parse().ok()).expect("row index");
        assert_eq!(k, dst.len(), "rows out of order: {line}");
        let _stack = it.next();
        let values = it
            .map(|h| f64::from_bits(u64::from_str_radix(h, 16).expect("hex f64")))
            .collect();
        dst.push(values);
    }
    assert!(
        text.lines().any(|l| l == "done"),
        "firmware output is incomplete"
    );
    rows
}

/// Which output column is what (for the messages).
fn column_name(n: usize, c: usize) -> String {
    match c {
        0..=2 => format!("F_d[{c}]"),
        3..=5 => format!("M_d[{}]", c - 3),
        6 => "status".into(),
        7 => "iterations".into(),
        _ if c < 8 + 3 * n => format!("gamma_{}[{}]", (c - 8) / 3, (c - 8) % 3),
        _ if c >= output_len(n) => {
            let j = c - output_len(n);
            let names = [
                "horizon", "x0[0]", "x0[1]", "x0[2]", "v0[0]", "v0[1]", "v0[2]", "w0[0]", "w0[1]",
                "w0[2]", "Fe[0]", "Fe[1]", "Fe[2]", "Te[0]", "Te[1]", "Te[2]", "Fc[0]", "Fc[1]",
                "Fc[2]", "Tc[0]", "Tc[1]", "Tc[2]",
            ];
            format!("robust {}", names.get(j).copied().unwrap_or("?"))
        }
        _ => {
            let k = c - 8 - 3 * n;
            let (q, j) = (k / 8, k % 8);
            match j {
                0 => format!("lambda_{q}"),
                1..=3 => format!("tau_{q}[{}]", j - 1),
                _ => format!("rotor_{q}[{}]", j - 4),
            }
        }
    }
}

/// Compares one tick's rows; returns (values, bit-identical values, largest scaled difference).
fn compare(
    what: &str,
    n: usize,
    host: &[Vec<f64>],
    fw: &[Vec<f64>],
    source: &Path,
) -> (usize, usize, f64) {
    assert_eq!(
        host.len(),
        fw.len(),
        "{what}: {} host rows, {} firmware rows in {}",
        host.len(),
        fw.len(),
        source.display()
    );
    let (mut values, mut identical, mut worst) = (0, 0, 0.0f64);
    let mut reported = 0;
    for (k, (h, f)) in host.iter().zip(fw).enumerate() {
        assert_eq!(h.len(), f.len(), "{what} row {k}: row lengths differ");
        for (c, (a, b)) in h.iter().zip(f).enumerate() {
            values += 1;
            if a.to_bits() == b.to_bits() {
                identical += 1;
                continue;
            }
            if c == 6 || c == 7 {
                panic!(
                    "{what} row {k}: {} differs: host {a}, firmware {b}",
                    column_name(n, c)
                );
            }
            let scaled = (a - b).abs() / a.abs().max(1.0);
            worst = worst.max(scaled);
            if reported < 20 {
                reported += 1;
                eprintln!(
                    "{what} row {k} {}: host {a:e} firmware {b:e} (diff {:.1e}, {} ulp)",
                    column_name(n, c),
                    (a - b).abs(),
                    a.to_bits().abs_diff(b.to_bits())
                );
            }
            assert!(
                scaled <= 1e-12,
                "{what} row {k} {}: host {a:e}, firmware {b:e} in {}",
                column_name(n, c),
                source.display()
            );
        }
    }
    (values, identical, worst)
}

#[test]
fn host_build_matches_the_firmware_under_qemu() {
    let files: Vec<PathBuf> = match std::env::var("SMQT_FIRMWARE_OUTPUT") {
        Ok(list) if !list.is_empty() => list.split(':').map(PathBuf::from).collect(),
        _ => vec![root().join("firmware/cortex-m7/expected/m7.txt")],
    };
    let host = host_rows();
    assert_eq!(host[0].len(), states::S3QT.len());
    assert!(
        host[0].len() >= 100 && host[1].len() >= 100,
        "a few hundred states"
    );
    for file in &files {
        let text = std::fs::read_to_string(file)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", file.display()));
        let fw = firmware_rows(&text);
        let mut line = format!("{}:", file.display());
        for (i, (kind, n)) in KINDS.iter().enumerate() {
            let (v, same, worst) = compare(kind, *n, &host[i], &fw[i], file);
            line.push_str(&format!(
                " {kind} {same}/{v} values bit-identical (largest scaled difference {worst:.1e});"
            ));
        }
        println!("{line}");
    }
}

/// The firmware's robust ticks make the calls of the simulation's one shared tick: the same rows,
/// times and measurements through `smqt_sim::tick::Tick::control` of the built-in scenario with
/// the firmware's `[controller.robust]` give the same wrench, thrusts Γᵢ, prediction and
/// estimate: bit for bit for the S3QT, to 1e-9 for the S2QT (see below).
/// The scenario builds its own model, gains and allocator from its file, so this also checks
/// that the firmware's settings are the scenario's.
#[test]
fn the_robust_ticks_are_the_shared_tick_of_the_simulation() {
    fn check<const N: usize>(
        name: &str,
        rows: &[&[f64]],
        spacing: f64,
        tol: f64,
        mut firmware: impl FnMut(u32, &TickInput<N>) -> ticks::RobustCommands<N>,
    ) {
        let mut scenario = smqt_sim::scenario::builtin(name).expect("built-in scenario");
        scenario.controller.robust = Some(ticks::robust_config());
        let compiled = scenario.compile().expect("scenario compiles");
        let config = compiled.get::<N>().expect("quadrotor count");
        let mut shared = smqt_sim::tick::Tick::new(config).expect("shared tick");
        for (k, row) in (0u32..).zip(rows) {
            let input = TickInput::<N>::from_row(row);
            let fw = firmware(k, &input);
            let now = f64::from(k) * spacing;
            let measurement = smqt_core::stack::Measurement {
                state: input.state,
                time: now - ticks::ROBUST_LATENCY,
                tip_force_world: None,
            };
            let out = shared.control(
                &smqt_sim::tick::ToolCommand::Controller,
                now,
                &measurement,
                &input.reference,
            );
            let a = out.allocation.expect("allocated");
            let r = out.robust.expect("robust layer");
            let values = |w: &smqt_core::Wrench,
                          g: &[smqt_core::Vec3; N],
                          r: &smqt_core::robust::RobustOutput| {
                let mut v: Vec<f64> = w.to_vector().iter().copied().collect();
                g.iter().for_each(|x| v.extend(x.iter()));
                v.push(r.horizon);
                for x in [
                    r.predicted.position,
                    r.predicted.velocity,
                    r.predicted.omega,
                ] {
                    v.extend(x.iter());
                }
                v.extend(r.estimate.to_vector().iter());
                v.extend(r.compensated.to_vector().iter());
                v
            };
            let here = values(&out.wrench, &a.gammas, &r);
            let there = values(&fw.commands.wrench, &fw.commands.gammas, &fw.robust);
            for (c, (x, y)) in here.iter().zip(&there).enumerate() {
                assert!(
                    (x - y).abs() <= tol * x.abs().max(1.0),
                    "{name} row {k} value {c}: {x:e} in the shared tick, {y:e} in the firmware's"
                );
            }
        }
    }
    let s3: Vec<&[f64]> = states::S3QT.iter().map(|r| &r[..]).collect();
    let s2: Vec<&[f64]> = states::S2QT.iter().map(|r| &r[..]).collect();
    let mut r3 = ticks::robust_s3qt_tick(&states::S3QT_CONFIG, states::S3QT_SPACING).unwrap();
    check::<3>("s3qt-pose", &s3, states::S3QT_SPACING, 0.0, |k, i| {
        r3.run(k, i)
    });
    let mut r2 = ticks::robust_s2qt_tick(&states::S2QT_CONFIG, states::S2QT_SPACING).unwrap();
    // the S2QT scenario's closed-form allocator, built from its file, rounds its first thrusts
    // 2 ulp away from the firmware's (`ClosedFormAllocator::new(s2qt_ideal, default)`); through the
    // command history those bits reach the observer and the prediction: so 1e-9 here, relative
    // to max(1, |x|), and bit for bit for the S3QT
    check::<2>("s2qt-rectangle", &s2, states::S2QT_SPACING, 1e-9, |k, i| {
        r2.run(k, i)
    });
}

/// Rewrites `firmware/cortex-m7/src/states.rs` from the built-in scenarios.
#[test]
#[ignore = "rewrites the recorded states (run by hand, see firmware/README.md)"]
fn record_states() {
    let text = recorder::states_source();
    let path = root().join("firmware/cortex-m7/src/states.rs");
    std::fs::write(&path, text).expect("write states.rs");
    println!("wrote {}", path.display());
}

mod recorder {
    //! States from the host simulation: the *measured* tool state the controller saw, the
    //! quadrotors' attitudes and rates, and the tool reference at each recorded frame. Only
    //! `smqt_sim::scenario::builtin`, `smqt_sim::runner::run_to_memory` and the `Frame` fields
    //! are used.

    use smqt_core::{so3, Rot3, Vec3};
    use smqt_sim::record::Frame;

    use super::ticks::{input_len, Commands, TickConfig, TickInput};

    /// Rows per tick kind.
    pub const ROWS: usize = 150;

    /// The S3QT settings of `s3qt-pose`: `smqt_sim::scenario::s3qt_gains()` (k_e 4, k_y 2.5,
    /// k_x 10, k_ω 2.5, k_R 8), default attitude gains (800 s⁻², 36 s⁻¹), yaw along the tool's N
    /// axis. Checked against the simulation's own wrench in [`check_against_frames`].
    pub const S3QT_CONFIG: TickConfig = TickConfig {
        gains: [4.0, 2.5, 10.0, 2.5, 8.0],
        roll_damping: None,
        attitude_gains: [800.0, 36.0],
        yaw: None,
    };
    /// The S2QT settings of `s2qt-rectangle`: `s2qt_gains()` (k_e 3, k_y 2.5, k_x 8, k_ω 1.6,
    /// k_R 10), the controller's default roll damping, default attitude gains, tool-N yaw.
    pub const S2QT_CONFIG: TickConfig = TickConfig {
        gains: [3.0, 2.5, 8.0, 1.6, 10.0],
        roll_damping: None,
        attitude_gains: [800.0, 36.0],
        yaw: None,
    };

    fn rot(q: &[f64; 4]) -> Rot3 {
        super::ticks::rotation_of(q)
    }

    /// One input row from frame `k`, and whether its reference was at rest (the recorded
    /// reference rates are then exactly zero).
    fn row(frames: &[Frame], k: usize, n: usize) -> (Vec<f64>, bool) {
        let f = &frames[k];
        let (a, b) = (
            &frames[k.saturating_sub(1)],
            &frames[(k + 1).min(frames.len() - 1)],
        );
        let h = b.t - a.t;
        let mut out = Vec::with_capacity(input_len(n));
        let m = &f.tool_measured;
        out.extend(m.position_world);
        out.extend(m.velocity_world);
        out.extend(m.attitude);
        out.extend(m.omega_tool);
        // The frame records y_d, ẏ_d and R_d; ÿ_d, ω_d and ω̇_d are central differences over the
        // neighbouring frames (ω_d in the desired tool frame: Ṙ_d = R_d S(ω_d)).
        out.extend(f.tip_ref_position_world);
        out.extend(f.tip_ref_velocity_world);
        let acc: Vec<f64> = (0..3)
            .map(|i| (b.tip_ref_velocity_world[i] - a.tip_ref_velocity_world[i]) / h)
            .collect();
        out.extend(acc.iter());
        out.extend(f.ref_attitude);
        let omega = |p: &Frame, q: &Frame| -> Vec3 {
            so3::log(&(rot(&p.ref_attitude).inverse() * rot(&q.ref_attitude))) / (q.t - p.t)
        };
        let w = omega(a, b);
        let w_dot = if k > 0 && k + 1 < frames.len() {
            (omega(f, b) - omega(a, f)) / (0.5 * h)
        } else {
            Vec3::zeros()
        };
        out.extend(w.iter());
        out.extend(w_dot.iter());
        out.extend((rot(&f.ref_attitude) * Vec3::x()).iter());
        for q in f.quads.iter().take(n) {
            out.extend(q.attitude);
            out.extend(q.omega_body);
        }
        assert_eq!(out.len(), input_len(n));
        let at_rest = f.tip_ref_velocity_world == [0.0; 3]
            && acc.iter().all(|v| *v == 0.0)
            && w == Vec3::zeros()
            && w_dot == Vec3::zeros();
        (out, at_rest)
    }

    /// `ROWS` rows evenly spaced over a run of the built-in scenario `name`, and their spacing
    /// $\Delta$ (s: row `k` is the frame of time $k\Delta$, checked to 1e-9 s).
    fn record(name: &str, n: usize) -> (Vec<(Vec<f64>, Frame, bool)>, f64) {
        let scenario = smqt_sim::scenario::builtin(name).expect("built-in scenario");
        let (_, frames) = smqt_sim::runner::run_to_memory(&scenario).expect("scenario runs");
        assert!(frames.len() >= ROWS, "{name}: {} frames", frames.len());
        let step = frames.len() / ROWS;
        let spacing = frames[step].t - frames[0].t;
        let rows: Vec<_> = (0..ROWS)
            .map(|i| {
                let (r, at_rest) = row(&frames, i * step, n);
                (r, frames[i * step].clone(), at_rest)
            })
            .collect();
        for (k, (_, f, _)) in rows.iter().enumerate() {
            // the frame times are sums of the control period: k Δ to rounding
            assert!(
                (f.t - frames[0].t - k as f64 * spacing).abs() < 1e-9,
                "{name}: row {k} at {} s, not {k} x {spacing} s",
                f.t
            );
        }
        (rows, spacing)
    }

    fn spacing_source(name: &str, var: &str, spacing: f64) -> String {
        format!(
            "/// Time between two recorded rows of `{name}` (s): the robust ticks take row `k` as the\n\
             /// tick at `k * {var}` (`ticks::RobustTick::run`).\n\
             pub const {var}: f64 = {spacing:?};\n\n"
        )
    }

    /// Where the reference is at rest, the tick's wrench on the recorded state must be the one
    /// the simulation's controller computed (`Frame::wrench_desired`): this checks that the
    /// firmware's settings are the scenario's.
    fn check_against_frames<const N: usize>(
        name: &str,
        rows: &[(Vec<f64>, Frame, bool)],
        tick: impl Fn(&TickInput<N>) -> Commands<N>,
    ) {
        let mut checked = 0;
        for (r, f, at_rest) in rows {
            if !at_rest {
                continue;
            }
            let c = tick(&TickInput::<N>::from_row(r));
            let w = c.wrench.to_vector();
            for i in 0..6 {
                assert!(
                    (w[i] - f.wrench_desired[i]).abs() <= 1e-9 * (1.0 + w[i].abs()),
                    "{name} t = {}: wrench[{i}] {} here, {} in the simulation",
                    f.t,
                    w[i],
                    f.wrench_desired[i]
                );
            }
            checked += 1;
        }
        assert!(checked >= 5, "{name}: only {checked} rows at rest");
        println!("{name}: wrench of {checked} rows at rest equals the simulation's");
    }

    fn config_source(name: &str, var: &str, c: &TickConfig) -> String {
        format!(
            "/// Tick settings of `{name}`.\npub static {var}: TickConfig = TickConfig {{\n    \
             gains: {:?},\n    roll_damping: {:?},\n    attitude_gains: {:?},\n    yaw: {:?},\n}};\n\n",
            c.gains, c.roll_damping, c.attitude_gains, c.yaw
        )
    }

    fn rows_source(
        name: &str,
        var: &str,
        n: usize,
        rows: &[(Vec<f64>, Frame, bool)],
        recorded: usize,
    ) -> String {
        let mut s = format!(
            "/// {} input rows from `{name}` (layout: `ticks::TickInput::from_row`).\n\
             pub static {var}: [[f64; {}]; {}] = [\n",
            rows.len(),
            input_len(n),
            rows.len()
        );
        for (k, (r, f, _)) in rows.iter().enumerate() {
            if k == recorded {
                s.push_str(&format!(
                    "    // --- {} stressed rows: recorded rows with the tool displaced \
                     horizontally (`recorder::stressed`) ---\n",
                    rows.len() - recorded
                ));
            }
            let v: Vec<String> = r.iter().map(|x| format!("{x:?}")).collect();
            s.push_str(&format!(
                "    // t = {:?} s\n    [{}],\n",
                f.t,
                v.join(", ")
            ));
        }
        s.push_str("];\n\n");
        s
    }

    /// Rows added to the S3QT set to exercise the real-time SOCP's iterations: no frame of the
    /// built-in S3QT scenarios has an active cone (the least-norm thrusts fit, zero Newton
    /// steps), so these are recorded rows with the measured tool position displaced
    /// horizontally by 0.4–2.4 m, which asks for more lateral force than the cones allow.
    pub const STRESSED: usize = 50;

    fn stressed(rows: &[(Vec<f64>, Frame, bool)]) -> Vec<(Vec<f64>, Frame, bool)> {
        (0..STRESSED)
            .map(|k| {
                let (mut r, f, _) = rows[(3 * k) % rows.len()].clone();
                let d = 0.4 + 2.0 * k as f64 / STRESSED as f64;
                let angle = 2.0 * std::f64::consts::PI * k as f64 / 7.0;
                r[0] += d * angle.cos();
                r[1] += d * angle.sin();
                (r, f, false)
            })
            .collect()
    }

    /// The whole `states.rs`.
    pub fn states_source() -> String {
        let (mut s3, s3_spacing) = record("s3qt-pose", 3);
        let (s2, s2_spacing) = record("s2qt-rectangle", 2);
        // fresh ticks per row: the wrench does not depend on the allocator's warm start
        check_against_frames::<3>("s3qt-pose", &s3, |i| {
            super::ticks::s3qt_tick(&S3QT_CONFIG).expect("tick").run(i)
        });
        check_against_frames::<2>("s2qt-rectangle", &s2, |i| {
            super::ticks::s2qt_tick(&S2QT_CONFIG).expect("tick").run(i)
        });
        let extra = stressed(&s3);
        s3.extend(extra);
        let mut s = String::from(
            "//! Recorded tick inputs for the firmware and `tests/firmware_compare.rs`: every row is\n\
             //! a measured tool state, its reference and the quadrotors' attitudes from a host run\n\
             //! of a built-in scenario (`smqt_sim::runner::run_to_memory`), evenly spaced over the\n\
             //! run. Generated by `cargo test -p smqt --test firmware_compare -- --ignored\n\
             //! record_states`; do not edit.\n\n\
             #![cfg_attr(rustfmt, rustfmt::skip)]\n\n\
             use crate::ticks::TickConfig;\n\n",
        );
        s.push_str(&config_source("s3qt-pose", "S3QT_CONFIG", &S3QT_CONFIG));
        s.push_str(&config_source(
            "s2qt-rectangle",
            "S2QT_CONFIG",
            &S2QT_CONFIG,
        ));
        s.push_str(&spacing_source("s3qt-pose", "S3QT_SPACING", s3_spacing));
        s.push_str(&spacing_source(
            "s2qt-rectangle",
            "S2QT_SPACING",
            s2_spacing,
        ));
        s.push_str(&rows_source("s3qt-pose", "S3QT", 3, &s3, ROWS));
        s.push_str(&rows_source("s2qt-rectangle", "S2QT", 2, &s2, ROWS));
        s
    }
}
