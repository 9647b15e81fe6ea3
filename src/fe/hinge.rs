//! The costal-break hinge law (paper §2; state machine of docs §2.3).
//!
//! `intact` (stiffness k_T) switches to `buckled` (α·k_T) when |θ| > θc; `buckled` returns to
//! `intact` when θ returns to zero (reaches 0 or changes sign). The spring moment is k·θ with
//! the current k, so buckling drops it from k_T·θc to α·k_T·θc.

use serde::Serialize;

/// Which wing is simulated (paper §4.2): no hinge, a hinge that never buckles, a buckling hinge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WingCase {
    /// Homogeneous wing: one continuous beam, no costal break.
    Homog,
    /// Costal break that never buckles (linear spring k_T).
    Cb,
    /// Costal break with the buckling law (θc, α).
    Buckle,
}

impl WingCase {
    pub fn name(self) -> &'static str {
        match self {
            WingCase::Homog => "homog",
            WingCase::Cb => "cb",
            WingCase::Buckle => "buckle",
        }
    }
    pub fn has_hinge(self) -> bool {
        !matches!(self, WingCase::Homog)
    }
}

/// State of the hinge. `Buckled` remembers the sign of θ at buckling, so that the return
/// through zero can be detected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HingeState {
    Intact,
    Buckled { positive: bool },
}

impl HingeState {
    pub fn is_buckled(self) -> bool {
        matches!(self, HingeState::Buckled { .. })
    }
    /// 0 for intact, 1 for buckled (for tables).
    pub fn code(self) -> u8 {
        self.is_buckled() as u8
    }
}

/// The law itself: thresholds and stiffnesses, and whether it may buckle at all.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HingeLaw {
    pub k_t: f64,
    pub alpha: f64,
    pub theta_c: f64,
    pub can_buckle: bool,
    /// Dashpot c_h in parallel with the spring: moment c_h·θ̇ [N·m·s/rad] (0: none).
    pub dashpot: f64,
    /// Of the spring energy released at buckling, ½(1 − α)k_Tθ², the fraction a snap
    /// dissipates from the wing's motion (0: none); see [`snap_scale`].
    pub snap_fraction: f64,
}

impl HingeLaw {
    /// The law of `wing`'s costal break in `case` (it may buckle only in `buckle`).
    pub fn of(wing: &super::params::WingParams, case: WingCase) -> Self {
        HingeLaw {
            k_t: wing.hinge.k_t_nm_per_rad,
            alpha: wing.hinge.alpha,
            theta_c: wing.hinge.theta_c_rad,
            can_buckle: case == WingCase::Buckle,
            dashpot: wing.hinge.damping_nms_per_rad,
            snap_fraction: wing.hinge.snap_fraction,
        }
    }

    /// Spring stiffness in a state: k_T intact, α·k_T buckled.
    #[inline]
    pub fn stiffness(&self, s: HingeState) -> f64 {
        match s {
            HingeState::Intact => self.k_t,
            HingeState::Buckled { .. } => self.alpha * self.k_t,
        }
    }

    /// The state after a hinge angle θ is reached from state `s` (one transition at most).
    #[inline]
    pub fn next_state(&self, s: HingeState, theta: f64) -> HingeState {
        match s {
            HingeState::Intact if self.can_buckle && theta.abs() > self.theta_c => {
                HingeState::Buckled {
                    positive: theta > 0.0,
                }
            }
            HingeState::Buckled { positive } if self.returned_to_zero(positive, theta) => {
                HingeState::Intact
            }
            other => other,
        }
    }

    #[inline]
    fn returned_to_zero(&self, positive: bool, theta: f64) -> bool {
        if positive {
            theta <= 0.0
        } else {
            theta >= 0.0
        }
    }

    /// The energy a snap takes at the transition from → to at hinge angle θ: the set fraction
    /// of the spring energy the buckling releases, ½(1 − α)k_Tθ² (0 unless it buckles now).
    pub fn snap_energy(&self, from: HingeState, to: HingeState, theta: f64) -> f64 {
        if self.snap_fraction > 0.0 && self.can_buckle && !from.is_buckled() && to.is_buckled() {
            self.snap_fraction * 0.5 * (1.0 - self.alpha) * self.k_t * theta * theta
        } else {
            0.0
        }
    }

    /// The crossing function g(θ) whose zero marks the transition out of `s`:
    /// intact: |θ| − θc (positive once buckled); buckled: −θ·sign (positive once past zero).
    /// Used by event location to find the crossing inside a step.
    pub fn crossing(&self, s: HingeState, theta: f64) -> f64 {
        match s {
            HingeState::Intact => theta.abs() - self.theta_c,
            HingeState::Buckled { positive } => {
                if positive {
                    -theta
                } else {
                    theta
                }
            }
        }
    }
}

/// The snap at buckling: the wing's motion relative to its root's rigid motion, v_d = q̇ − q̇_rig,
/// is scaled by s so that the kinetic energy falls by ΔE, T(q̇_rig + s·v_d) = T(q̇) − ΔE: with
/// T_d = ½v_dᵀMv_d and X = q̇_rigᵀMv_d, T_d s² + X s − (T_d + X − ΔE) = 0, the root in [0, 1]. (An
/// impulsive couple at the hinge alone cannot do it: on a fine mesh the hinge DOFs' own inertia
/// is tiny and such a couple reaches almost none of the motion.) The most a snap can take is
/// T_d + X (all motion relative to the root's stopped), so ΔE is capped there. Returns
/// (s, ΔE taken).
pub fn snap_scale(t_d: f64, x: f64, energy: f64) -> (f64, f64) {
    let most = t_d + x;
    if !(energy > 0.0 && t_d > 0.0 && most > 0.0) {
        return (1.0, 0.0);
    }
    if energy >= most {
        return (0.0, most);
    }
    let c = -(t_d + x - energy);
    let s = (-x + (x * x - 4.0 * t_d * c).max(0.0).sqrt()) / (2.0 * t_d);
    (s.clamp(0.0, 1.0), energy)
}

/// Illinois regula falsi on [lo, hi] with g(lo) = glo ≤ 0 < g(hi) = ghi: stops when |g| ≤ tol_g
/// or the bracket is shorter than tol_x (at most 100 evaluations). Returns the last x evaluated,
/// the last g, and the bracket's upper end.
pub fn illinois(
    (mut lo, mut hi): (f64, f64),
    (mut glo, mut ghi): (f64, f64),
    tol_g: f64,
    tol_x: f64,
    mut g_at: impl FnMut(f64) -> f64,
) -> (f64, f64, f64) {
    let mut side = 0i32;
    let mut x = hi;
    let mut g_last = ghi;
    for _ in 0..100 {
        x = if ghi != glo {
            (lo * ghi - hi * glo) / (ghi - glo)
        } else {
            0.5 * (lo + hi)
        };
        if !(x > lo && x < hi) {
            x = 0.5 * (lo + hi);
        }
        let g = g_at(x);
        g_last = g;
        if g.abs() <= tol_g || hi - lo <= tol_x {
            break;
        }
        if g > 0.0 {
            hi = x;
            ghi = g;
            if side == 1 {
                glo *= 0.5;
            }
            side = 1;
        } else {
            lo = x;
            glo = g;
            if side == -1 {
                ghi *= 0.5;
            }
            side = -1;
        }
    }
    (x, g_last, hi)
}

/// Event location on the sub-step length τ ∈ (0, remaining]: g0 is the crossing function at
/// τ = 0 (≤ 0), g1 at τ = remaining (> 0), and `g_at(τ)` takes a trial step of length τ and
/// returns its crossing function. On return the last trial taken is the one at the returned τ,
/// on the crossed side (g ≥ 0) unless the bracket closed first.
pub fn locate_crossing(
    remaining: f64,
    g0: f64,
    g1: f64,
    tol: f64,
    mut g_at: impl FnMut(f64) -> f64,
) -> f64 {
    let (tau, g_last, hi) = illinois(
        (0.0, remaining),
        (g0.min(0.0), g1),
        tol,
        1e-14 * remaining,
        &mut g_at,
    );
    // the committed sub-step must reach the crossing
    if g_last < 0.0 && tau < hi {
        g_at(hi);
        return hi;
    }
    tau
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> HingeLaw {
        HingeLaw {
            dashpot: 0.0,
            snap_fraction: 0.0,
            k_t: 7e-6,
            alpha: 0.11,
            theta_c: 0.1,
            can_buckle: true,
        }
    }

    #[test]
    fn switches_above_theta_c_and_back_at_zero() {
        let l = law();
        let mut s = HingeState::Intact;
        for th in [0.0, 0.05, 0.1, -0.1] {
            s = l.next_state(s, th);
            assert_eq!(s, HingeState::Intact, "θ = {th} is not above θc");
        }
        s = l.next_state(s, -0.1000001);
        assert_eq!(s, HingeState::Buckled { positive: false });
        // stays buckled while θ keeps its sign, even below θc (hysteresis)
        for th in [-0.2, -0.05, -1e-9] {
            s = l.next_state(s, th);
            assert!(s.is_buckled(), "θ = {th}");
        }
        s = l.next_state(s, 0.0);
        assert_eq!(
            s,
            HingeState::Intact,
            "reaching zero restores the intact spring"
        );
        s = l.next_state(s, 0.2);
        assert_eq!(s, HingeState::Buckled { positive: true });
        s = l.next_state(s, -0.3);
        assert_eq!(
            s,
            HingeState::Intact,
            "a sign change restores the intact spring"
        );
        assert!((l.stiffness(HingeState::Buckled { positive: true }) - 0.11 * 7e-6).abs() < 1e-20);
    }

    #[test]
    fn cb_never_buckles() {
        let l = HingeLaw {
            dashpot: 0.0,
            snap_fraction: 0.0,
            can_buckle: false,
            ..law()
        };
        let mut s = HingeState::Intact;
        for th in [0.5, 1.0, -3.0, 10.0] {
            s = l.next_state(s, th);
            assert_eq!(s, HingeState::Intact);
        }
    }

    #[test]
    fn crossing_changes_sign_at_the_transition() {
        let l = law();
        assert!(
            l.crossing(HingeState::Intact, 0.09) < 0.0
                && l.crossing(HingeState::Intact, 0.11) > 0.0
        );
        let b = HingeState::Buckled { positive: true };
        assert!(l.crossing(b, 0.01) < 0.0 && l.crossing(b, -0.01) > 0.0);
    }
}
