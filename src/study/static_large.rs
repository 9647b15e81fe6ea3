//! The Fig. 6 load-cell protocol on the co-rotational wing (`static --deflection large`): the
//! clamp turns the base in steps to ψ, the load cell is a fixed frictionless point P = (X, 0) of
//! the plane (where the undeformed wing's point X was), and the wing may slide along it. Each
//! step is a static equilibrium, Newton on f_int(q) = f_cell(q) from the last step's shape, with
//! the cell as a stiff unilateral penalty at the closest point of the vein's polyline; the cell
//! force is what it measures. The hinge law is applied after each equilibrium, as in the
//! small-angle protocol (`static_test.rs`), whose steps, phases and outputs this shares.

use super::static_test::{
    protocol, test_wing, validate, Phase, StaticResult, StaticSpec, StaticStep,
};
use crate::error::{Error, Result};
use crate::fe::corot::{Band5Full, CorotModel, Frames, FIXED_LARGE, ROOT_ROTATION_LARGE};
use crate::fe::large::{max_abs, static_newton_update};
use crate::fe::{DampingSpec, HingeState, Rayleigh, WingParams};

/// Penalty stiffness of the cell, in units of the clamped wing's stiffness at X (1/c(X)): the
/// force is then short of the rigid cell's by about 1e-6 relative.
const CELL_STIFFNESS_OVER_WING: f64 = 1e6;

/// The cell's contact with the vein polyline at q: (segment, ξ, unit normal n, penetration δ)
/// with δ = n·(c − P) > 0 when the wing has passed the cell (n the segment's left normal).
fn cell_contact(m: &CorotModel, q: &[f64], p: (f64, f64)) -> Option<(usize, f64, (f64, f64), f64)> {
    let mut best: Option<(f64, usize, f64)> = None;
    for e in 0..m.elements.len() {
        let a = m.node_position(e, q);
        let b = m.node_position(e + 1, q);
        let d = (b.0 - a.0, b.1 - a.1);
        let l2 = d.0 * d.0 + d.1 * d.1;
        let xi = (((p.0 - a.0) * d.0 + (p.1 - a.1) * d.1) / l2).clamp(0.0, 1.0);
        let c = (a.0 + xi * d.0, a.1 + xi * d.1);
        let dist2 = (c.0 - p.0).powi(2) + (c.1 - p.1).powi(2);
        if best.is_none_or(|b| dist2 < b.0) {
            best = Some((dist2, e, xi));
        }
    }
    let (_, e, xi) = best?;
    // off the tip: the wing has slipped past the cell
    if e + 1 == m.elements.len() && xi >= 1.0 {
        return None;
    }
    let a = m.node_position(e, q);
    let b = m.node_position(e + 1, q);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l = (dx * dx + dy * dy).sqrt();
    let n = (-dy / l, dx / l);
    let c = (a.0 + xi * dx, a.1 + xi * dy);
    let delta = n.0 * (c.0 - p.0) + n.1 * (c.1 - p.1);
    Some((e, xi, n, delta))
}

/// Static equilibrium at base angle ψ from the shape in (q, frames), in place; returns the cell
/// force [N] (0 when the wing has left the cell) and the material coordinate of the contact [m].
fn equilibrium(
    m: &CorotModel,
    psi: f64,
    k_hinge: f64,
    cell: (f64, f64),
    k_cell: f64,
    q: &mut [f64],
    frames: &mut Frames,
) -> Result<(f64, f64)> {
    let n = q.len();
    let mut f = vec![0.0; n];
    let mut kt = Band5Full::zeros(n);
    let mut fr1 = frames.clone();
    q[ROOT_ROTATION_LARGE] = psi;
    let mut prev = f64::INFINITY;
    for it in 0..60 {
        f.iter_mut().for_each(|x| *x = 0.0);
        kt.clear();
        m.internal_force(q, frames, k_hinge, &mut f, Some((&mut kt, 1.0)));
        let mut force = 0.0;
        let mut x_contact = 0.0;
        // residual r = f_cell − f_int, the cell pushing along −n at the contact point
        f.iter_mut().for_each(|x| *x = -*x);
        if let Some((e, xi, nv, delta)) = cell_contact(m, q, cell) {
            if delta > 0.0 {
                force = k_cell * delta;
                x_contact = (1.0 - xi) * m.nodes_x[e] + xi * m.nodes_x[e + 1];
                let (uw, w) = ([m.node_uw[e], m.node_uw[e + 1]], [1.0 - xi, xi]);
                for (u, wi) in uw.iter().zip(w) {
                    f[u[0]] -= wi * force * nv.0;
                    f[u[1]] -= wi * force * nv.1;
                }
                let dofs = [uw[0][0], uw[0][1], uw[1][0], uw[1][1]];
                let comp = [nv.0, nv.1, nv.0, nv.1];
                let wts = [w[0], w[0], w[1], w[1]];
                for p in 0..4 {
                    for r in 0..=p {
                        if p == r || dofs[p] != dofs[r] {
                            kt.add_sym(
                                dofs[p],
                                dofs[r],
                                k_cell * wts[p] * wts[r] * comp[p] * comp[r],
                            );
                        }
                    }
                }
            }
        }
        let worst = f[FIXED_LARGE..].iter().fold(0.0, |a, x| max_abs(a, *x));
        if !worst.is_finite() {
            return Err(Error::Other("static load-cell solve diverged".into()));
        }
        let scale = force.max(1e-300);
        if worst <= 1e-10 * scale || (it > 0 && worst <= 1e-7 * scale && worst > 0.5 * prev) {
            return Ok((force, x_contact));
        }
        prev = worst;
        let dq = static_newton_update(m, &kt, &mut f, q, frames, &mut fr1)?;
        if dq <= 1e-15 * m.params.total_length_m() {
            return Ok((force, x_contact));
        }
    }
    Err(Error::Other(format!(
        "static load-cell Newton did not converge at a base angle of {:.4} deg",
        psi.to_degrees()
    )))
}

/// The protocol of [`super::static_test::run_static`] on the co-rotational wing.
pub fn run_static_large(wing: &WingParams, spec: &StaticSpec) -> Result<StaticResult> {
    validate(wing, spec)?;
    let [(c_intact, _), (c_buckled, _)] =
        super::static_test::unit_response(wing, spec.test, spec.load_cell_x_m)?;
    let (w, case) = test_wing(wing, spec.test);
    let m = CorotModel::with_damping(&w, case, DampingSpec::Coefficients(Rayleigh::NONE))?;
    let x = spec.load_cell_x_m;
    let cell = (x, 0.0);
    let k_cell = CELL_STIFFNESS_OVER_WING / c_intact;
    let law = m.law;
    let mut state = HingeState::Intact;
    let mut q = m.rigidly_turned(0.0);
    let mut frames = m.initial_frames();
    let mut psi_done = 0.0f64;
    let l = m.params.total_length_m();
    let mut slipped_at: Option<f64> = None;
    let mut x_last = x;
    // advances the shape to ψ in sub-steps small enough for Newton; None: the wing slipped off
    // the cell's tip side (no equilibrium in contact near the last one, the contact at the tip)
    let mut advance = |q: &mut Vec<f64>,
                       frames: &mut Frames,
                       psi_done: &mut f64,
                       psi: f64,
                       s: HingeState|
     -> Result<Option<f64>> {
        let k_h = m.law.stiffness(s);
        let mut sub = 1usize;
        loop {
            let (q0, f0, x0) = (q.clone(), frames.clone(), x_last);
            let mut result = Ok((0.0, x_last));
            for i in 1..=sub {
                let a = *psi_done + (psi - *psi_done) * i as f64 / sub as f64;
                result = equilibrium(&m, a, k_h, cell, k_cell, q, frames);
                match &result {
                    Ok((_, xc)) => x_last = *xc,
                    Err(_) => break,
                }
            }
            match result {
                Ok((f, _)) => {
                    *psi_done = psi;
                    return Ok(Some(f));
                }
                Err(_) if x_last > 0.97 * l => {
                    // the tip slid past the cell: free, rigidly turned (the spring unloads)
                    *q = m.rigidly_turned(psi);
                    *frames = m.initial_frames();
                    let mut fr = frames.clone();
                    m.frames_of(q, frames, &mut fr);
                    *frames = fr;
                    *psi_done = psi;
                    return Ok(None);
                }
                Err(e) if sub >= 64 => return Err(e),
                Err(_) => {
                    *q = q0;
                    *frames = f0;
                    x_last = x0;
                    sub *= 4;
                }
            }
        }
    };
    let steps = protocol(spec, |psi_deg, phase| {
        let psi = psi_deg.to_radians();
        let mut f = 0.0;
        let mut changed = false;
        if slipped_at.is_none() {
            match advance(&mut q, &mut frames, &mut psi_done, psi, state)? {
                Some(force) => {
                    f = force;
                    let next = law.next_state(state, m.hinge_angle(&q));
                    changed = next != state;
                    if changed {
                        state = next;
                        f = advance(&mut q, &mut frames, &mut psi_done, psi, state)?.unwrap_or(0.0);
                    }
                }
                None => slipped_at = Some(psi_deg),
            }
        }
        let buckled_here = changed && state.is_buckled();
        let step = StaticStep {
            base_angle_deg: psi_deg,
            phase,
            force_n: f,
            hinge_angle_rad: m.hinge_angle(&q),
            hinge_buckled: state.is_buckled(),
            buckled_here,
            lift_off: f == 0.0,
            small_angle_ok: true,
        };
        Ok((step, buckled_here || slipped_at == Some(psi_deg)))
    })?;
    let buckled_at = steps
        .iter()
        .find(|s| s.buckled_here && s.phase == Phase::Loading)
        .map(|s| s.base_angle_deg);
    Ok(StaticResult {
        test: spec.test,
        load_cell_x_m: x,
        beyond_small_angle: false,
        steps,
        buckled_at_base_angle_deg: buckled_at,
        slipped_off_at_base_angle_deg: slipped_at,
        compliance_intact: c_intact,
        compliance_buckled: c_buckled,
    })
}
