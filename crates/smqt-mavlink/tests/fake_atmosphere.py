"""The air of the fake ArduCopters (fake_arducopter.py, fake_arducopter_autopilot.py): the ISO 2533
standard atmosphere's troposphere, written from the standard (not from smqt's
crates/smqt-mavlink/src/sitl/atmosphere.rs, which the fakes check), for the density compensation
ArduCopter documents for its motors: every output divided by rho/rho_0 at the vehicle's altitude."""

G0 = 9.80665  # m/s^2
T0 = 288.15  # K
LAPSE = 0.0065  # K/m
R_AIR = 287.053  # J/(kg K)
R_EARTH = 6356766.0  # m, of the geopotential altitude


def density_ratio(z):
    """rho/rho_0 at geometric altitude z (m): (1 - L h / T0)^(g0 / (L R) - 1), h = r_E z / (r_E + z)."""
    h = R_EARTH * z / (R_EARTH + z)
    return (1.0 - LAPSE * h / T0) ** (G0 / (LAPSE * R_AIR) - 1.0)


def home_altitude(argv, default=0.0):
    """The altitude (m) of `--home LAT,LON,ALT,HDG` on a SITL command line."""
    for k, a in enumerate(argv[:-1]):
        if a == "--home":
            return float(argv[k + 1].split(",")[2])
    return default
