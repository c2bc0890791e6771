//! `smqt design --optimize` end to end (docs/DESIGN_OPTIMISATION.md): the best design written
//! as a scenario that `smqt check` and `smqt design` accept, bad design files refused with
//! file:line:column and exit 2, an unwritable output refused before the search.

mod common;

use common::{optimize_with_plots, run, small_design, smqt, write};

#[test]
fn the_best_design_passes_check_and_design() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "small.toml", &small_design());
    let best = dir.path().join("best.toml");
    let (code, out, err) = run(smqt()
        .args(["design", "--optimize"])
        .arg(&f)
        .arg("-o")
        .arg(&best));
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("after (best found): guaranteed tip force"),
        "{out}"
    );
    assert!(
        out.contains("before (start design): guaranteed tip force"),
        "{out}"
    );
    assert!(out.contains("binding direction"), "{out}");
    let (code, out, err) = run(smqt().arg("check").arg(&best));
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("ok: "), "{out}");
    let (code, out, err) = run(smqt()
        .args(["design", "--tilt-steps", "2", "--max-tilt-deg", "0"])
        .arg(&best));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("3 quadrotors"), "{out}");
    // --json: the same run as JSON, reproducible (same seed, same numbers)
    let (code, a, _) = run(smqt().args(["design", "--json", "--optimize"]).arg(&f));
    let (_, b, _) = run(smqt().args(["design", "--json", "--optimize"]).arg(&f));
    assert_eq!(code, 0);
    assert_eq!(a, b);
    let v: serde_json::Value = serde_json::from_str(&a).unwrap();
    assert!(v["after"]["guaranteed"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_design_files_exit_2_with_their_location() {
    let dir = tempfile::tempdir().unwrap();
    for (bad, at) in [
        (
            small_design().replace("budget = 40", "budjet = 40"),
            "bad.toml:24:1: optimizer.budjet: unknown field `budjet`",
        ),
        (
            small_design().replace("phi_deg = [30.0, 65.0]", "phi_deg = [30.0, 95.0]"),
            "bad.toml:11:18: attachment.phi_deg[1]: must be in (0, 90]",
        ),
        (
            small_design().replace("seed = 3", "seed = \"three\""),
            "bad.toml:23:8: optimizer.seed: invalid type",
        ),
    ] {
        let f = write(dir.path(), "bad.toml", &bad);
        let out = dir.path().join("never.toml");
        let (code, _, err) = run(smqt()
            .current_dir(dir.path())
            .args(["design", "--optimize", "bad.toml", "-o"])
            .arg(&out));
        assert_eq!(code, 2, "{err}");
        assert!(err.starts_with(&format!("error: {at}")), "{err}");
        assert!(!out.exists());
        let _ = f;
    }
    // a missing file, a directory
    let (code, _, err) = run(smqt()
        .args(["design", "--optimize"])
        .arg(dir.path().join("nope.toml")));
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = run(smqt().args(["design", "--optimize"]).arg(dir.path()));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("directory"), "{err}");
}

#[test]
fn an_unwritable_output_is_refused_before_the_search() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(
        dir.path(),
        "small.toml",
        &small_design().replace("budget = 40", "budget = 100000"),
    );
    let t0 = std::time::Instant::now();
    let (code, _, err) = run(smqt()
        .args(["design", "--optimize"])
        .arg(&f)
        .args(["-o", "/proc/smqt-no-such-dir/best.toml"]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/proc/smqt-no-such-dir/best.toml"), "{err}");
    // the 100 000-evaluation search did not run
    assert!(t0.elapsed() < std::time::Duration::from_secs(10));
}

/// A range of counts, the rotor-disk clearance, the total-mass limit and a Pareto front, end to
/// end: the report lists every count (the one over the mass limit with its reason), says the
/// disks are clear, and prints the front; the JSON carries the same (`by_quadrotors`, `front`).
#[test]
fn a_range_of_counts_and_a_front_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let text = small_design()
        .replace("name = \"slice\"", "name = \"slice\"\nquadrotors = [3, 4]")
        .replace(
            "min_separation = 0.5",
            "min_separation = 0.5\nforce_closure = true\nrotor_radius = 0.1\nmax_total_mass = 2.6",
        )
        + "\n[pareto]\npoints = 3\n";
    let f = write(dir.path(), "range.toml", &text);
    let plots = dir.path().join("plots");
    let (code, out, err) = optimize_with_plots(&f, &plots, &[]);
    assert_eq!(code, 0, "{err}");
    // the front's figure beside the envelopes, a PNG (its signature)
    let png = std::fs::read(plots.join("pareto-front.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(out.contains("counts searched (the best kept):"), "{out}");
    assert!(out.contains("* N = 3:"), "{out}");
    assert!(
        out.contains("N = 4: not searched: the tool and 4 quadrotors weigh"),
        "{out}"
    );
    assert!(out.contains("rotor disks (arm + 0.100 m) clear"), "{out}");
    assert!(
        out.contains("Pareto front, guaranteed force against force-closure margin"),
        "{out}"
    );
    let (code, out, err) = run(smqt().args(["design", "--json", "--optimize"]).arg(&f));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["by_quadrotors"].as_array().unwrap().len(), 2);
    assert!(!v["front"].as_array().unwrap().is_empty());
    assert_eq!(v["rotor_radius"], 0.1);
}

/// A front against a second tip force: the report names it and its unit (N), the JSON's
/// `front_objective` says `tip-force` in `N` with its directions, each point's `second` is in N,
/// and the figure is written.
#[test]
fn a_front_against_a_second_tip_force_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let text = small_design()
        + "\n[pareto]\npoints = 3\n[pareto.objective.tip-force]\ndirections = \"tasks\"\n\
           task = [{ direction = [1.0, 0.0, 0.0] }]\n";
    let f = write(dir.path(), "second.toml", &text);
    let plots = dir.path().join("plots");
    let (code, out, err) = optimize_with_plots(&f, &plots, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains(
            "Pareto front, guaranteed force against guaranteed tip force over the front's 1 direction"
        ),
        "{out}"
    );
    assert!(out.contains(" N, second "), "{out}");
    let png = std::fs::read(plots.join("pareto-front.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let (code, out, err) = run(smqt().args(["design", "--json", "--optimize"]).arg(&f));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["front_objective"]["name"], "tip-force");
    assert_eq!(v["front_objective"]["unit"], "N");
    assert_eq!(v["front_objective"]["directions"][0][0], 1.0);
    let front = v["front"].as_array().unwrap();
    assert!(!front.is_empty());
    assert!(front
        .iter()
        .all(|p| p["second"].as_f64().unwrap() > 0.0 && p["floor_deg"].is_null()));
}
