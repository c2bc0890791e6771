//! Zero heap allocations in the tick that turns the measured tool attitude and the allocated
//! thrusts into N framed `SET_ATTITUDE_TARGET` messages (signed and unsigned), counted on this
//! thread by `allocation_counter`'s global allocator; and the counter is live.
use smqt_core::{so3, Rot3, Vec3};
use smqt_mavlink::link::{FrameBuf, Framer, Inbound, SigningKey};
use smqt_mavlink::setpoint::{SetpointEncoder, VehicleTarget};
use smqt_mavlink::thrust_curve::ThrustCurve;

fn encoder() -> SetpointEncoder<3> {
    let curve = ThrustCurve::expo(30.0, 0.3).unwrap();
    SetpointEncoder::new(core::array::from_fn(|i| VehicleTarget {
        system_id: 1 + i as u8,
        component_id: 1,
        curve,
        yaw_rad: 0.2 * i as f64,
    }))
}

#[test]
fn the_setpoint_tick_does_not_allocate() {
    let enc = encoder();
    let key = SigningKey::from_bytes([3; 32]);
    let mut framers: [Framer; 3] = core::array::from_fn(|i| {
        let f = Framer::new(245, 191);
        if i == 1 {
            f.with_signing(key.clone(), 0)
        } else {
            f
        }
    });
    let mut out = [FrameBuf::default(); 3];
    let mut inbound = Inbound::new(None, 245, None);
    // warm up once outside the counted region
    let _ = enc.encode(
        &[Vec3::z(); 3],
        &Rot3::identity(),
        0,
        &mut framers,
        &mut out,
    );
    let mut accepted = 0u64;
    let stats = allocation_counter::measure(|| {
        for k in 0..1000u32 {
            let t = f64::from(k) * 1e-2;
            let r0 = so3::exp(&Vec3::new(0.1 * t.sin(), -0.05 * t.cos(), 0.3 * t));
            let mut gammas = [
                Vec3::new(0.5 * t.cos(), 0.2, 6.0),
                Vec3::new(-0.3, 0.4 * t.sin(), 5.5),
                Vec3::new(0.0, 0.0, 7.0),
            ];
            if k % 100 == 99 {
                gammas[2] = Vec3::new(f64::NAN, 0.0, 1.0);
            }
            let sps = enc.encode(&gammas, &r0, k, &mut framers, &mut out);
            std::hint::black_box(&sps);
            // the receiving side's filter is allocation-free too
            inbound.accept(out[0].as_bytes(), None, |_| accepted += 1);
        }
    });
    assert_eq!(stats.count_total, 0, "{stats:?}");
    assert!(out.iter().all(|b| !b.as_bytes().is_empty()));
    // the unsigned vehicle-0 frames were decoded: the loop did real work
    assert_eq!(accepted, 1000);
    let probe = allocation_counter::measure(|| {
        std::hint::black_box(Box::new(1u64));
    });
    assert_eq!(probe.count_total, 1);
}
