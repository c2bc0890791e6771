//! Starting and stopping N ArduCopter SITL processes for `smqt sitl --physics ardupilot-json
//! --ardupilot-bin PATH`: the user's own `arducopter` build, run with the command line
//! ArduPilot's SITL takes (`libraries/AP_HAL_SITL/SITL_cmdline.cpp`, as `sim_vehicle.py` uses it).
//! smqt ships no ArduPilot code, no binary and no build recipe.
//!
//! Instance $i$ (0-based, the scenario's quadrotor order) runs in its own directory
//! `DIR/instance-i` (its `eeprom.bin`, logs, and the `stdout.log` / `stderr.log` of the process)
//! as
//! ```text
//! BIN --model JSON --speedup S -I i --sysid FIRST+i --home LAT,LON,ALT,HDG
//!     --sim-address 127.0.0.1 --sim-port-out PORT_i --serial0 tcp:0
//!     --defaults [USER.parm,]DIR/instance-i/smqt.parm
//! ```
//! - `-I i` moves every port of the instance by 10 i (MAVLink SERIAL0 on TCP 5760 + 10 i);
//! - `--serial0 tcp:0`: SERIAL0 listens on that port *without waiting* — SITL's default,
//!   `tcp:0:wait` (`AP_HAL_SITL/SITL_State.h`, `UARTDriver.cpp`), holds the firmware's boot until
//!   a client connects, so no physics frame would come (and no EKF settle) before the ground
//!   station does;
//!   `--sim-port-out` after it names the physics port smqt bound for it (9002 + 10 i by
//!   default; any port with a custom base);
//! - `--sysid` sets `MAV_SYSID`; every instance has the same `--home` (the plant's NED origin),
//!   so that their positions share one frame;
//! - `smqt.parm` ([`smqt_params`]), read after the user's defaults (later files win): the quad-X
//!   frame and the motors' curve the physics inverts ([`super::ardupilot_physics::MotorCurve`]),
//!   battery compensation off (the physics has no battery), and the vehicle's hover thrust
//!   fraction as `MOT_THST_HOVER` (ArduCopter's start value; it learns it in flight).
//!
//! **Stopping.** SITL ignores SIGTERM while it waits for physics, so [`Launched::stop`] sends
//! SIGTERM, waits [`GRACE`] for a clean exit, then kills (SIGKILL) and reaps every process;
//! [`Launched`]'s `Drop` does the same, so every path out of `smqt sitl` (an error, a panic
//! unwinding, Ctrl-C) stops them.

use std::ffi::OsString;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use super::ardupilot_physics::MotorCurve;

/// Wait between SIGTERM and SIGKILL.
pub const GRACE: Duration = Duration::from_millis(500);
/// ArduPilot's default SITL location (CMAC in `Tools/autotest/locations.txt`), heading north.
pub const DEFAULT_HOME: &str = "-35.363261,149.165230,584,0";
/// [`DEFAULT_HOME`]'s altitude (m above mean sea level; the physics' default air, checked
/// against [`DEFAULT_HOME`] by `arguments_follow_sitl_command_line`).
pub use super::ardupilot_physics::DEFAULT_HOME_ALTITUDE;

/// What to start.
#[derive(Clone, Debug, PartialEq)]
pub struct LaunchSpec {
    /// The user's `arducopter` binary.
    pub binary: PathBuf,
    /// The user's defaults file(s), read before smqt's parameters.
    pub defaults: Option<PathBuf>,
    /// `LAT,LON,ALT,HDG` (deg, deg, m, deg) of every instance.
    pub home: String,
    /// MAVLink system id of instance 0 (instance $i$: this + $i$).
    pub first_sysid: u8,
    /// SITL's `--speedup` (lock-step SITL runs as fast as the physics answers; 1 by default).
    pub speedup: f64,
    /// Where the instances' directories go.
    pub dir: PathBuf,
}

/// The parameters smqt gives one instance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InstanceParams {
    /// The motors' curve.
    pub motors: MotorCurve,
    /// The hover thrust as a fraction of the four rotors' maximum.
    pub hover_fraction: f64,
}

/// Why the instances could not start.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// A bad option (names it).
    #[error("{0}")]
    Option(String),
    /// A file or a process.
    #[error("{what}: {source}")]
    Io {
        /// what was being done
        what: String,
        /// the OS error
        source: std::io::Error,
    },
}

/// ArduCopter's `MOT_THST_HOVER` range (AP_MotorsMulticopter.h: 0.125–0.6875).
pub const THST_HOVER_RANGE: [f64; 2] = [0.125, 0.6875];

/// The `smqt.parm` text of one instance (ArduPilot's parameter file: `NAME VALUE` lines).
pub fn smqt_params(p: &InstanceParams) -> String {
    let m = &p.motors;
    let hover = p
        .hover_fraction
        .clamp(THST_HOVER_RANGE[0], THST_HOVER_RANGE[1]);
    let mut s =
        String::from("# written by smqt sitl --physics ardupilot-json: what its physics assumes\n");
    for (name, v) in [
        ("FRAME_CLASS", 1.0),
        ("FRAME_TYPE", 1.0),
        ("MOT_PWM_MIN", m.pwm_range[0]),
        ("MOT_PWM_MAX", m.pwm_range[1]),
        ("MOT_SPIN_MIN", m.spin[0]),
        ("MOT_SPIN_MAX", m.spin[1]),
        ("MOT_THST_EXPO", m.expo),
        ("MOT_BAT_VOLT_MAX", 0.0),
        ("MOT_BAT_VOLT_MIN", 0.0),
        ("MOT_THST_HOVER", hover),
    ] {
        let _ = writeln!(s, "{name} {v}");
    }
    s
}

/// Instance `i`'s arguments (module doc); `params` is its `smqt.parm`, `physics_port` the port
/// smqt bound for it.
pub fn instance_args(
    spec: &LaunchSpec,
    i: usize,
    params: &Path,
    physics_port: u16,
) -> Vec<OsString> {
    let sysid = usize::from(spec.first_sysid) + i;
    let mut defaults = OsString::new();
    if let Some(d) = &spec.defaults {
        defaults.push(d.as_os_str());
        defaults.push(",");
    }
    defaults.push(params.as_os_str());
    let mut a: Vec<OsString> = Vec::new();
    for s in ["--model", "JSON", "--speedup"] {
        a.push(s.into());
    }
    a.push(spec.speedup.to_string().into());
    a.push("-I".into());
    a.push(i.to_string().into());
    a.push("--sysid".into());
    a.push(sysid.to_string().into());
    a.push("--home".into());
    a.push(spec.home.clone().into());
    a.push("--sim-address".into());
    a.push("127.0.0.1".into());
    a.push("--sim-port-out".into());
    a.push(physics_port.to_string().into());
    a.push("--serial0".into());
    a.push("tcp:0".into());
    a.push("--defaults".into());
    a.push(defaults);
    a
}

/// Checks `home` is `LAT,LON,ALT,HDG` with a latitude in [−90, 90], a longitude in
/// [−180, 180] and an altitude the physics' atmosphere models ([`super::atmosphere`]).
pub fn check_home(home: &str) -> Result<(), String> {
    home_altitude(home).map(|_| ())
}

/// The altitude (m above mean sea level) of a checked `home` ([`check_home`]).
pub fn home_altitude(home: &str) -> Result<f64, String> {
    let parts: Vec<&str> = home.split(',').collect();
    let nums: Option<Vec<f64>> = parts.iter().map(|p| p.trim().parse().ok()).collect();
    match nums {
        Some(v) if v.len() == 4 && v.iter().all(|x| x.is_finite()) => {
            if !(-90.0..=90.0).contains(&v[0]) || !(-180.0..=180.0).contains(&v[1]) {
                Err(format!("--home {home}: latitude must be in [-90, 90] and longitude in [-180, 180]"))
            } else {
                super::atmosphere::check_altitude(v[2]).map_err(|e| format!("--home {home}: {e}"))?;
                Ok(v[2])
            }
        }
        _ => Err(format!(
            "--home {home}: expected LAT,LON,ALT,HDG (degrees, degrees, metres, degrees), e.g. {DEFAULT_HOME}"
        )),
    }
}

/// The started instances; stopped on drop.
#[derive(Debug)]
pub struct Launched {
    children: Vec<(usize, Child)>,
    dir: PathBuf,
    /// Instances already reported by [`Launched::exited`].
    reported: Vec<usize>,
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> LaunchError {
    let what = what.into();
    move |source| LaunchError::Io { what, source }
}

impl Launched {
    /// Starts one instance per entry of `params` (and of `physics_ports`), each in its own
    /// directory under `spec.dir` (module doc). On a failure the ones already started are
    /// stopped.
    pub fn start(
        spec: &LaunchSpec,
        params: &[InstanceParams],
        physics_ports: &[u16],
    ) -> Result<Self, LaunchError> {
        check_home(&spec.home).map_err(LaunchError::Option)?;
        if !(spec.speedup.is_finite() && spec.speedup > 0.0) {
            return Err(LaunchError::Option(format!(
                "--speedup must be positive (got {})",
                spec.speedup
            )));
        }
        if params.len() != physics_ports.len() {
            return Err(LaunchError::Option(format!(
                "{} instances but {} physics ports",
                params.len(),
                physics_ports.len()
            )));
        }
        if usize::from(spec.first_sysid) + params.len() > 256 || spec.first_sysid == 0 {
            return Err(LaunchError::Option(format!(
                "system ids {} .. {} are not all in 1..=255",
                spec.first_sysid,
                usize::from(spec.first_sysid) + params.len().saturating_sub(1)
            )));
        }
        if let Some(d) = &spec.defaults {
            if d.to_string_lossy().contains(',') {
                return Err(LaunchError::Option(format!(
                    "--defaults {}: ArduPilot reads a comma as a list separator; rename the file",
                    d.display()
                )));
            }
            if !d.is_file() {
                return Err(LaunchError::Option(format!(
                    "--defaults {}: no such file",
                    d.display()
                )));
            }
        }
        // the binary is named in every message, and checked before anything starts
        let bin = spec
            .binary
            .canonicalize()
            .map_err(io(format!("--ardupilot-bin {}", spec.binary.display())))?;
        let defaults = match &spec.defaults {
            Some(d) => Some(
                d.canonicalize()
                    .map_err(io(format!("--defaults {}", d.display())))?,
            ),
            None => None,
        };
        std::fs::create_dir_all(&spec.dir).map_err(io(format!("create {}", spec.dir.display())))?;
        // each instance runs in its own directory: a relative path given to it (its smqt.parm)
        // would be read from there, so the directory is made absolute
        let dir = spec
            .dir
            .canonicalize()
            .map_err(io(format!("{}", spec.dir.display())))?;
        let spec = LaunchSpec {
            defaults,
            dir,
            ..spec.clone()
        };
        let mut me = Self {
            children: Vec::with_capacity(params.len()),
            dir: spec.dir.clone(),
            reported: Vec::new(),
        };
        for (i, (p, &port)) in params.iter().zip(physics_ports.iter()).enumerate() {
            let d = spec.dir.join(format!("instance-{i}"));
            std::fs::create_dir_all(&d).map_err(io(format!("create {}", d.display())))?;
            let parm = d.join("smqt.parm");
            std::fs::write(&parm, smqt_params(p))
                .map_err(io(format!("write {}", parm.display())))?;
            let out = std::fs::File::create(d.join("stdout.log"))
                .map_err(io(format!("create {}", d.join("stdout.log").display())))?;
            let err = std::fs::File::create(d.join("stderr.log"))
                .map_err(io(format!("create {}", d.join("stderr.log").display())))?;
            let child = Command::new(&bin)
                .args(instance_args(&spec, i, &parm, port))
                .current_dir(&d)
                .stdin(Stdio::null())
                .stdout(out)
                .stderr(err)
                .spawn()
                .map_err(io(format!("start {} (instance {i})", bin.display())))?;
            me.children.push((i, child));
        }
        Ok(me)
    }

    /// The instances' directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The process ids, in instance order.
    pub fn pids(&self) -> Vec<u32> {
        self.children.iter().map(|(_, c)| c.id()).collect()
    }

    /// The instances that exited since the last call (each reported once), with a message
    /// naming each, its exit status and its log.
    pub fn exited(&mut self) -> Vec<(usize, String)> {
        let mut out = Vec::new();
        for (i, c) in &mut self.children {
            if self.reported.contains(i) {
                continue;
            }
            if let Ok(Some(status)) = c.try_wait() {
                self.reported.push(*i);
                out.push((
                    *i,
                    format!(
                        "ArduPilot instance {i} exited ({status}); its output: {}",
                        self.dir
                            .join(format!("instance-{i}"))
                            .join("stderr.log")
                            .display()
                    ),
                ));
            }
        }
        out
    }

    /// SIGTERM, [`GRACE`], SIGKILL, reap (module doc). Idempotent.
    pub fn stop(&mut self) {
        if self.children.is_empty() {
            return;
        }
        for (_, c) in &mut self.children {
            if let Ok(None) = c.try_wait() {
                terminate(c);
            }
        }
        let until = Instant::now() + GRACE;
        while Instant::now() < until
            && self
                .children
                .iter_mut()
                .any(|(_, c)| matches!(c.try_wait(), Ok(None)))
        {
            std::thread::sleep(Duration::from_millis(10));
        }
        for (_, c) in &mut self.children {
            if let Ok(None) = c.try_wait() {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
        self.children.clear();
    }
}

impl Drop for Launched {
    fn drop(&mut self) {
        self.stop();
    }
}

#[cfg(unix)]
fn terminate(c: &Child) {
    use nix::sys::signal::{kill, Signal};
    use nix::unistd::Pid;
    if let Ok(pid) = i32::try_from(c.id()) {
        // a pid this process started and has not reaped (try_wait said it runs): still ours
        let _ = kill(Pid::from_raw(pid), Signal::SIGTERM);
    }
}

#[cfg(not(unix))]
fn terminate(_c: &Child) {}

#[cfg(test)]
mod tests {
    use super::*;

    /// The command line as SITL_cmdline.cpp reads it: `-I` before `--sim-port-out` (the port
    /// given wins over 9002 + 10 i), the user's defaults before smqt's.
    #[test]
    fn arguments_follow_sitl_command_line() {
        let spec = LaunchSpec {
            binary: "/x/arducopter".into(),
            defaults: Some("/u/copter.parm".into()),
            home: DEFAULT_HOME.into(),
            first_sysid: 1,
            speedup: 1.0,
            dir: "/tmp/d".into(),
        };
        let a: Vec<String> =
            instance_args(&spec, 2, Path::new("/tmp/d/instance-2/smqt.parm"), 9022)
                .into_iter()
                .map(|s| s.into_string().unwrap())
                .collect();
        assert_eq!(
            a.join(" "),
            "--model JSON --speedup 1 -I 2 --sysid 3 --home -35.363261,149.165230,584,0 \
             --sim-address 127.0.0.1 --sim-port-out 9022 --serial0 tcp:0 \
             --defaults /u/copter.parm,/tmp/d/instance-2/smqt.parm"
        );
        let p = smqt_params(&InstanceParams {
            motors: MotorCurve::default(),
            hover_fraction: 0.9,
        });
        assert!(
            p.contains("\nMOT_SPIN_MIN 0.15\n") && p.contains("\nMOT_THST_EXPO 0.65\n"),
            "{p}"
        );
        assert!(p.contains("\nMOT_THST_HOVER 0.6875\n"), "{p}"); // clamped to ArduCopter's range
        assert!(check_home("1,2,3").is_err());
        assert!(check_home("91,2,3,0").is_err());
        assert!(check_home(DEFAULT_HOME).is_ok());
        assert_eq!(home_altitude(DEFAULT_HOME), Ok(DEFAULT_HOME_ALTITUDE));
        assert!(check_home("1,2,20000,0").is_err());
    }
}
