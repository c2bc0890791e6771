//! `smqt design --plot-dir DIR` (docs/DESIGN_OPTIMISATION.md, "Plots"): the force-envelope
//! figures written, PNGs of the documented size, for `--optimize` (start and best) and for the
//! analysis (one design, also with `-q`); a folder that cannot be written refused (exit 2)
//! before the search.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

mod common;

use common::{optimize_with_plots, run, small_design, smqt, write};

/// The (width, height) a PNG declares, read by the PNG specification (ISO/IEC 15948, 5.2 and
/// 11.2.2): the 8-byte signature, then the first chunk, IHDR (4-byte length 13, the type
/// `IHDR`, width and height as big-endian u32).
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 33, "{} bytes", bytes.len());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[8..16], b"\x00\x00\x00\x0dIHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

/// The two figures in `dir`, of the sizes envelope_plot.rs documents (POLAR_SIZE, SPHERE_SIZE)
/// and more than 20 kB each (a blank 1400 × 800 white PNG compresses to about 4 kB: drawn).
fn assert_figures(dir: &Path) {
    for (name, size) in [
        ("envelope-polar.png", (1400, 860)),
        ("envelope-3d.png", (1400, 800)),
    ] {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        assert_eq!(png_size(&bytes), size, "{name}");
        assert!(bytes.len() > 20_000, "{name}: {} bytes", bytes.len());
    }
}

#[test]
fn the_optimisation_plots_its_envelopes_before_and_after() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "small.toml", &small_design());
    // missing folders are created, as for -o
    let plots = dir.path().join("figures/envelope");
    let (code, out, err) = optimize_with_plots(&f, &plots, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("after (best found): guaranteed tip force"),
        "{out}"
    );
    for name in ["envelope-polar.png", "envelope-3d.png"] {
        let line = format!("wrote {}", plots.join(name).display());
        assert!(out.contains(&line), "{out}");
    }
    assert_figures(&plots);
    // --json: stdout is the JSON alone, the figures are still written
    std::fs::remove_dir_all(&plots).unwrap();
    let (code, out, err) = run(smqt()
        .args(["design", "--json", "--optimize"])
        .arg(&f)
        .arg("--plot-dir")
        .arg(&plots));
    assert_eq!(code, 0, "{err}");
    let _: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_figures(&plots);
}

#[test]
fn the_analysis_plots_one_envelope_also_when_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run(smqt()
        .args([
            "design",
            "--preset",
            "s2qt-prototype",
            "--tilt-steps",
            "2",
            "--max-tilt-deg",
            "0",
            "--plot-dir",
        ])
        .arg(dir.path()));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("wrote "), "{out}");
    assert_figures(dir.path());
    let quiet = dir.path().join("quiet");
    let (code, out, err) = run(smqt()
        .args(["-q", "design", "--preset", "s3qt", "--plot-dir"])
        .arg(&quiet));
    assert_eq!(code, 0, "{err}");
    assert_eq!(out, "");
    assert_figures(&quiet);
}

#[test]
fn a_bad_plot_folder_is_refused_before_the_search() {
    let dir = tempfile::tempdir().unwrap();
    // particle swarm spends its whole budget (CMA-ES would stop early on this 2-variable
    // slice): 100 000 evaluations, 600 000 SOCPs, minutes if the search ran
    let f = write(
        dir.path(),
        "small.toml",
        &small_design()
            .replace("budget = 40", "budget = 100000")
            .replace("algorithm = \"cmaes\"", "algorithm = \"pso\""),
    );
    assert!(std::fs::read_to_string(&f).unwrap().contains("\"pso\""));
    let file = write(dir.path(), "a-file", "x");
    for (bad, says) in [
        (
            PathBuf::from("/proc/smqt-no-such-dir"),
            "/proc/smqt-no-such-dir".to_string(),
        ),
        (
            file.clone(),
            format!("{} is a file, not a folder", file.display()),
        ),
        // clap refuses an empty value (PlotFiles::prepare would too)
        (
            PathBuf::from(""),
            "a value is required for '--plot-dir <DIR>'".to_string(),
        ),
    ] {
        let t0 = Instant::now();
        let (code, out, err) = optimize_with_plots(&f, &bad, &[]);
        assert_eq!(code, 2, "{bad:?}: {err}");
        assert!(err.contains(&says), "{bad:?}: {err}");
        assert_eq!(out, "", "{bad:?}");
        assert!(t0.elapsed() < Duration::from_secs(10), "{bad:?}");
    }
    // the analysis refuses it before its capability search too
    let (code, _, err) = run(smqt()
        .args(["design", "--preset", "s3qt", "--plot-dir"])
        .arg(&file));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is a file, not a folder"), "{err}");
}
