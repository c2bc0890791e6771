//! `smqt sitl --physics ardupilot-json` from the command line: its options refused with their
//! names where they do not apply, and a run against the fake ArduCopter SITL of smqt-mavlink's
//! tests (`crates/smqt-mavlink/tests/fake_arducopter.py`: records its argv, speaks the JSON
//! protocol lock-step, ignores SIGTERM) started by `--ardupilot-bin`, to its duration.

mod common;

use common::{run as out, smqt};

#[test]
fn options_of_the_other_mode_are_refused_by_name() {
    let base = ["sitl", "--builtin", "s2qt-rectangle"];
    for (extra, expect) in [
        (
            vec!["--physics-port", "9100"],
            "--physics-port needs --physics ardupilot-json",
        ),
        (
            vec!["--idle-timeout", "3"],
            "--idle-timeout needs --physics ardupilot-json",
        ),
        (
            vec!["--physics", "ardupilot-json", "--lockstep"],
            "--lockstep (it is always lock-step) is not an option of --physics ardupilot-json",
        ),
        (
            vec!["--physics", "ardupilot-json", "-o", "x.mcap"],
            "-o is not an option of --physics ardupilot-json",
        ),
        (
            vec!["--physics", "ardupilot-json", "--idle-timeout=-1"],
            "--idle-timeout must be a positive number of seconds (got -1)",
        ),
        (
            vec![
                "--physics",
                "ardupilot-json",
                "--ardupilot-bin",
                "/no/such/arducopter",
            ],
            "--ardupilot-bin /no/such/arducopter:",
        ),
        (
            vec![
                "--physics",
                "ardupilot-json",
                "--ardupilot-bin",
                "/bin/true",
                "--home",
                "1,2",
            ],
            "--home 1,2: expected LAT,LON,ALT,HDG",
        ),
        (vec!["--defaults", "x.parm"], "--ardupilot-bin"),
    ] {
        let mut args: Vec<&str> = base.to_vec();
        args.extend(&extra);
        if extra[0] == "--physics" {
            // free ports: nothing may be bound before the refusal, but a refusal after a bind
            // must not fail on a busy port
            args.extend(["--base-port", "0", "--physics-port", "0"]);
        }
        let (code, _, err) = out(smqt().args(&args));
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}

/// Two fake SITLs started and killed by smqt, 0.5 s of physics (600 rounds at 1200 Hz): exit
/// 0; stdout lists both physics ports, the mocap, the hover lines and `ready`; the end line
/// gives the rounds and the real-time factor; each fake got its instance number.
#[cfg(target_os = "linux")]
#[test]
fn fake_sitls_fly_to_the_duration() {
    let dir = std::env::temp_dir().join(format!("smqt-cli-apsitl-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // run where it is (executable in git): a fresh copy can fail to exec with ETXTBSY while
    // another test thread's fork still holds it open for writing
    let bin = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../smqt-mavlink/tests/fake_arducopter.py");
    let run = dir.join("run");
    let (code, stdout, stderr) = out(smqt().args([
        "sitl",
        "--builtin",
        "s2qt-rectangle",
        "--physics",
        "ardupilot-json",
        "--physics-port",
        "0",
        "--base-port",
        "0",
        "--duration",
        "0.5",
        "--idle-timeout",
        "20",
        "--ardupilot-bin",
        bin.to_str().unwrap(),
        "--ardupilot-dir",
        run.to_str().unwrap(),
    ]));
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    for want in [
        "physics 0  sysid 1",
        "physics 1  sysid 2",
        "mocap      sysid 200",
        "hover vehicle 1",
        "ready",
    ] {
        assert!(stdout.contains(want), "{want}: {stdout}");
    }
    assert!(
        stderr.contains("sitl ended (duration) at physics t 0.500 s: 600 rounds, real-time factor"),
        "{stderr}"
    );
    for i in 0..2 {
        let argv = std::fs::read_to_string(run.join(format!("instance-{i}/argv.txt"))).unwrap();
        assert!(argv.contains(&format!("\n-I\n{i}\n")), "{argv}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
