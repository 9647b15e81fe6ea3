//! The spin-up of Simo & Vu-Quoc (1986), a check of the large-deflection wing's rotating-root
//! kinematics: a beam with L = 10 m, EA = 2.8e7 N, EI = 1.4e4 N m², ρA = 1.2 kg/m, spun up by
//! φ̇ = (Ω/T)(t − (T/2π) sin(2πt/T)) for t ≤ T = 15 s, then Ω, undamped. The co-rotational wing
//! stays bounded at any Ω; the rotating-frame linear model without geometric stiffening,
//! M ẅ + (K − φ̇² M) w = −φ̈ ∫ρA x N, diverges once Ω passes the first bending frequency
//! (3.8 rad/s).

use crate::error::Result;
use crate::fe::band::{BandLdlt, SymBand};
use crate::fe::corot::CorotModel;
use crate::fe::large::{HhtAlpha, LargeIntegrator};
use crate::fe::model::FIXED;
use crate::fe::newmark::SwitchMode;
use crate::fe::{HingeState, WingCase, WingModel, WingParams};
use crate::sandbox::kinematics::ramp;
use serde::Serialize;

pub const RAMP_S: f64 = 15.0;

/// The beam as a (homogeneous) wing: two 5 m halves, A = 1 m², I = 5e-4 m⁴ inside d = 2 m.
pub fn beam(elements: usize) -> WingParams {
    let mut w = WingParams::yellowjacket_dried();
    w.name = "simo-vu-quoc".into();
    for b in [&mut w.beam1, &mut w.beam2] {
        b.length_m = 5.0;
        b.diameter_m = 2.0;
        b.youngs_modulus_pa = 2.8e7;
        b.density_kg_m3 = 1.2;
        b.area_override_m2 = Some(1.0);
        b.second_moment_override_m4 = Some(5e-4);
    }
    w.elements = elements;
    w.damping_ratio = 0.0;
    w
}

/// Tip deflection in the rotating frame against time, both models, for one Ω.
#[derive(Debug, Clone, Serialize)]
pub struct SpinUpRun {
    pub omega_rad_per_s: f64,
    pub t: Vec<f64>,
    pub corotational_tip_m: Vec<f64>,
    /// NaN once the linear model has diverged (|w| > 10 L).
    pub linear_tip_m: Vec<f64>,
    pub corotational_max_m: f64,
    pub linear_diverged: bool,
}

/// Runs both models to `t_end` with step `h` (HHT α = 0.05 for the co-rotational wing).
pub fn run_spinup(omega: f64, t_end: f64, h: f64, elements: usize) -> Result<SpinUpRun> {
    let w = beam(elements);
    let l = w.total_length_m();
    // co-rotational, inertial frame
    let m = CorotModel::new(&w, WingCase::Homog)?;
    let [tu, tw, _] = m.tip_dofs();
    let integ = LargeIntegrator::new(m, h, HhtAlpha { alpha: 0.05 }, SwitchMode::EndOfStep)?;
    let root = move |t: f64| {
        let (a, b, c) = ramp(0.0, omega, RAMP_S, t);
        [a, b, c]
    };
    let mut nothing = |_: f64, _: &mut [f64]| {};
    let mut st = integ.rest_state(&root, &mut nothing)?;
    // linear, rotating frame
    let lm = WingModel::new(&w, WingCase::Homog)?;
    let n = lm.n_dofs();
    let mut g = vec![0.0; n];
    let rho_a = w.beam1.rho_a();
    lm.add_distributed_force(&mut g, |x| -rho_a * x);
    let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut run = SpinUpRun {
        omega_rad_per_s: omega,
        t: vec![0.0],
        corotational_tip_m: vec![0.0],
        linear_tip_m: vec![0.0],
        corotational_max_m: 0.0,
        linear_diverged: false,
    };
    let steps = (t_end / h).round() as usize;
    for k in 1..=steps {
        integ.step(&mut st, &root, &mut nothing)?;
        let psi = st.root[0];
        let (x, y) = (l + st.q[tu], st.q[tw]);
        let tip = -psi.sin() * x + psi.cos() * y;
        run.corotational_max_m = run.corotational_max_m.max(tip.abs());
        let t = k as f64 * h;
        let lin = if run.linear_diverged {
            f64::NAN
        } else {
            let r = ramp(0.0, omega, RAMP_S, t);
            let kk =
                SymBand::lin_comb(1.0, &lm.stiffness(HingeState::Intact), -r.1 * r.1, &lm.mass);
            let keff = SymBand::lin_comb(0.25 * h * h, &kk, 1.0, &lm.mass);
            match BandLdlt::factor(&keff.trailing(FIXED)) {
                Ok(f) => {
                    let qs: Vec<f64> = (0..n)
                        .map(|i| q[i] + h * v[i] + 0.25 * h * h * a[i])
                        .collect();
                    let mut rhs: Vec<f64> = g.iter().map(|gi| r.2 * gi).collect();
                    let mq: Vec<f64> = qs.iter().map(|x| -x).collect();
                    kk.mul_acc(&mq, &mut rhs);
                    f.solve_in_place(&mut rhs[FIXED..]);
                    rhs[..FIXED].iter_mut().for_each(|x| *x = 0.0);
                    for i in 0..n {
                        v[i] += 0.5 * h * (a[i] + rhs[i]);
                        q[i] = qs[i] + 0.25 * h * h * rhs[i];
                    }
                    a = rhs;
                    lm.tip_deflection(&q)
                }
                Err(_) => f64::INFINITY,
            }
        };
        if lin.is_nan() || lin.abs() > 10.0 * l {
            run.linear_diverged = true;
        }
        run.t.push(t);
        run.corotational_tip_m.push(tip);
        run.linear_tip_m
            .push(if run.linear_diverged { f64::NAN } else { lin });
    }
    Ok(run)
}
