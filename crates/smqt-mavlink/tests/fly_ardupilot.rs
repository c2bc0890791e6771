//! `smqt fly` (the library's [`fly`]) against two SITL vehicles that follow ArduCopter's rules
//! ([`smqt_mavlink::sitl::ardupilot_rules`]: LAND not armable, setpoints dropped outside a
//! guided mode, a ground station's disarm refused in the air, the land detector, LAND's
//! disarm), booted in LAND as after a previous flight. Real time on loopback UDP, one SITL
//! thread; every wait bounded.
//!
//! What it checks, from the SITL's side (its notes), not from the flight's report alone:
//! - the flight completes ("done", phases mode → arm → stream → ramp-up → … → done): with the
//!   old order (arm first) the first arm is refused in LAND and the flight aborts at once;
//! - no setpoint was ever dropped for arriving outside GUIDED_NOGPS (the warm-up is flown);
//! - the tool stayed on its stand until the ramped thrust lifted it (no jump: the release came
//!   after the warm-up had started);
//! - "done" came only after the SITL disarmed every vehicle.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use smqt_mavlink::autopilot::Autopilot;
use smqt_mavlink::flight::config::Flight;
use smqt_mavlink::flight::run::fly;
use smqt_mavlink::sitl::ardupilot_rules::ArduMode;
use smqt_mavlink::sitl::clock::{serve, ClockMode, ServeLimits};
use smqt_mavlink::sitl::plant::sitl_scenario;
use smqt_mavlink::sitl::{Sitl, SitlOptions};
use smqt_sim::record::NullRecorder;
use smqt_sim::scenario::builtin;

/// The SITL thread: it returns every note as `(vehicle index or usize::MAX, SITL time, text)`.
type SitlThread = std::thread::JoinHandle<Vec<(usize, f64, String)>>;

/// Starts the SITL (ArduCopter rules, booted in `boot`) on free ports in a thread; returns the
/// flight file's text for it, the stop flag and the thread (which returns every note as
/// `(vehicle index or usize::MAX for the plant, SITL time, text)`).
fn start(boot: ArduMode) -> (String, Arc<AtomicBool>, SitlThread) {
    let (tx, rx) = mpsc::channel();
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let handle = std::thread::spawn(move || {
        let s = sitl_scenario(builtin("s2qt-rectangle").unwrap());
        let config = s.compile().unwrap().get::<2>().unwrap().clone();
        let opts = SitlOptions {
            base_port: 0,
            autopilot: Autopilot::Ardupilot,
            ardupilot_boot_mode: boot,
            ..SitlOptions::default()
        };
        let mut sitl = Sitl::<2>::new(config, &opts, false).unwrap();
        tx.send(sitl.endpoints()).unwrap();
        let mut notes = Vec::new();
        let limits = ServeLimits {
            duration: Some(120.0),
            stop: Some(stop2),
            idle_timeout: None,
        };
        serve(
            &mut sitl,
            ClockMode::RealTime,
            &limits,
            &mut NullRecorder,
            &mut |n| notes.push((n.index, n.t, n.text.clone())),
        );
        notes
    });
    let eps = rx.recv_timeout(Duration::from_secs(60)).unwrap();
    let mut text = format!(
        r#"
[flight]
rate_hz = 200
ramp_s = 0.5
mission_s = 1.0
warmup_s = 1.2
preflight_timeout_s = 10
[scenario]
builtin = "s2qt-rectangle"
[mocap]
url = "udp://{}"
system_id = {}
[safety]
max_tip_error = 0.3
max_tilt_deg = 45
geofence_min = [-10, -10, -10]
geofence_max = [10, 10, 5]
"#,
        eps[2].addr, eps[2].sysid
    );
    for e in &eps[..2] {
        text += &format!(
            "[[vehicles]]\nsystem_id = {}\nurl = \"udp://{}\"\nautopilot = \"ardupilot\"\nthrust_curve = {{ kind = \"scenario\" }}\n",
            e.sysid, e.addr
        );
    }
    (text, stop, handle)
}

#[test]
fn an_ardupilot_fleet_booted_in_land_flies_and_ends_disarmed() {
    let (text, stop, sitl) = start(ArduMode::Land);
    let flight = Flight::from_toml_source("flight.toml", &text, std::path::Path::new(".")).unwrap();
    let never = AtomicBool::new(false);
    let report = fly(
        &flight,
        &mut NullRecorder,
        &never,
        &|| "none".into(),
        &mut |l| eprintln!("{l}"),
    );
    stop.store(true, Ordering::Relaxed);
    let notes = sitl.join().unwrap();
    for n in &notes {
        eprintln!("sitl: {n:?}");
    }
    let report = report.unwrap();
    let phases: Vec<&str> = report.transitions.iter().map(|t| t.2.as_str()).collect();
    assert_eq!(
        report.outcome, "done",
        "{:?} {phases:?}",
        report.abort_reason
    );
    assert_eq!(phases[..3], ["mode", "arm", "stream"], "{phases:?}");
    // preflight saw and reported the boot mode
    assert!(
        report.transitions[0].3.contains("vehicle 0: LAND disarmed"),
        "{}",
        report.transitions[0].3
    );
    // nothing refused, nothing dropped
    for (_, _, text) in &notes {
        assert!(
            !text.contains("refused") || text.contains("DISARM"),
            "{text}"
        );
        assert!(!text.contains("dropped"), "{text}");
    }
    // released from the stand only once the ramped thrust carried the tool: after the warm-up
    // started (the thrust starts at idle) — not at the first setpoint
    let released = notes
        .iter()
        .find(|n| n.2.starts_with("released"))
        .map(|n| n.1);
    let armed = notes
        .iter()
        .filter(|n| n.2.starts_with("armed GUIDED_NOGPS"))
        .map(|n| n.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let released = released.expect("the tool was never released");
    assert!(
        released - armed > 0.5,
        "released {released:.3} s, armed {armed:.3} s"
    );
    // every vehicle's last arming note says disarmed (by the ground's disarm or LAND's)
    for i in 0..2 {
        let last = notes
            .iter()
            .rev()
            .find(|n| n.0 == i && (n.2.starts_with("armed") || n.2.contains("disarmed")))
            .unwrap();
        assert!(last.2.contains("disarmed"), "vehicle {i}: {last:?}");
    }
}
