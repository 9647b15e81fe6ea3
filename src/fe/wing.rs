//! The formulation seam: one wing under a transverse point force, integrated either by the
//! small-deflection Hermite wing (constant tangent: one solve per step on a cached
//! factorisation) or by the co-rotational large-deflection wing (Newton per step). The studies
//! read every output through here, so both formulations give the same quantities (SPEC §6, §10).

use super::corot::CorotModel;
use super::hinge::{HingeState, WingCase};
use super::large::{root_at_rest, HhtAlpha, LargeIntegrator, LargeState};
use super::loads::PointStencil;
use super::model::{DampingSpec, WingModel};
use super::newmark::{HingeEvent, Integrator, NewmarkScheme, SwitchMode, WingState};
use super::params::WingParams;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Which beam theory: the paper's small-deflection Euler–Bernoulli wing, or the co-rotational
/// wing valid at any rotation (SPEC §10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Deflection {
    #[default]
    Small,
    Large,
}

impl Deflection {
    pub fn name(self) -> &'static str {
        match self {
            Deflection::Small => "small",
            Deflection::Large => "large",
        }
    }
}

/// How the transverse point force acts on the large-deflection wing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LoadDirection {
    /// Fixed direction, along w of the undeformed wing (the paper's pulse).
    #[default]
    Dead,
    /// Turns with the loaded section (along its normal).
    Follower,
}

/// Everything that sets up a [`WingSim`] besides the wing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WingSimSpec {
    pub deflection: Deflection,
    pub case: WingCase,
    pub damping: DampingSpec,
    pub time_step_s: f64,
    pub switch: SwitchMode,
    /// Newmark parameters of the small wing.
    pub scheme: NewmarkScheme,
    /// HHT-α of the large wing (0: average acceleration).
    pub hht_alpha: f64,
    pub direction: LoadDirection,
    pub track_energy: bool,
}

/// A transverse point force on the large wing at material point x (node weights).
#[derive(Debug, Clone, Copy)]
pub struct LargePoint {
    /// (u, w) DOFs of the two nodes and the rotation DOF of the loaded section, and weights.
    uw: [[usize; 2]; 2],
    weights: [f64; 2],
    theta: usize,
    direction: LoadDirection,
}

impl LargePoint {
    fn new(m: &CorotModel, x: f64, direction: LoadDirection) -> Result<Self> {
        let (e, xi) = m.locate(x).ok_or_else(|| {
            Error::invalid(
                "load",
                "x",
                format!(
                    "{x} m lies outside the wing [0, {}] m",
                    m.params.total_length_m()
                ),
            )
        })?;
        let el = &m.elements[e];
        Ok(LargePoint {
            uw: [[el.dofs[0], el.dofs[1]], [el.dofs[3], el.dofs[4]]],
            weights: [1.0 - xi, xi],
            theta: if xi < 0.5 { el.dofs[2] } else { el.dofs[5] },
            direction,
        })
    }

    /// Adds force F (along +w of the undeformed wing, or of the section for a follower).
    fn add(&self, q: &[f64], f: &mut [f64], force: f64) {
        let (fx, fy) = match self.direction {
            LoadDirection::Dead => (0.0, force),
            LoadDirection::Follower => {
                let th = q[self.theta];
                (-force * th.sin(), force * th.cos())
            }
        };
        for (uw, wt) in self.uw.iter().zip(self.weights) {
            f[uw[0]] += wt * fx;
            f[uw[1]] += wt * fy;
        }
    }
}

/// One wing being integrated, in either formulation.
#[allow(clippy::large_enum_variant)]
pub enum WingSim {
    Small {
        integ: Integrator,
        state: WingState,
        point: PointStencil,
    },
    Large {
        integ: LargeIntegrator,
        state: LargeState,
        point: LargePoint,
    },
}

impl WingSim {
    /// The wing at rest at t = 0 under `force(0)` at x = `x_m`.
    pub fn new(
        wing: &WingParams,
        spec: &WingSimSpec,
        x_m: f64,
        force: &dyn Fn(f64) -> f64,
    ) -> Result<Self> {
        match spec.deflection {
            Deflection::Small => {
                let model = WingModel::with_damping(wing, spec.case, spec.damping)?;
                let integ = Integrator::new(model, spec.time_step_s, spec.scheme, spec.switch)?
                    .with_energy_tracking(spec.track_energy);
                let point = PointStencil::at(integ.model(), x_m)?;
                let state = integ.rest_state(&mut |t, f| point.add(f, force(t)));
                Ok(WingSim::Small {
                    integ,
                    state,
                    point,
                })
            }
            Deflection::Large => {
                let model = CorotModel::with_damping(wing, spec.case, spec.damping)?;
                let integ = LargeIntegrator::new(
                    model,
                    spec.time_step_s,
                    HhtAlpha {
                        alpha: spec.hht_alpha,
                    },
                    spec.switch,
                )?
                .with_energy_tracking(spec.track_energy);
                let point = LargePoint::new(integ.model(), x_m, spec.direction)?;
                let mut load = LargePointLoad { point, force };
                let state = integ.rest_state(&root_at_rest, &mut load)?;
                Ok(WingSim::Large {
                    integ,
                    state,
                    point,
                })
            }
        }
    }

    /// One step; returns the hinge events of the step.
    pub fn step(&mut self, force: &dyn Fn(f64) -> f64) -> Result<Vec<HingeEvent>> {
        match self {
            WingSim::Small {
                integ,
                state,
                point,
            } => Ok(integ.step(state, &mut |t, f| point.add(f, force(t))).events),
            WingSim::Large {
                integ,
                state,
                point,
            } => {
                let mut load = LargePointLoad {
                    point: *point,
                    force,
                };
                Ok(integ.step(state, &root_at_rest, &mut load)?.events)
            }
        }
    }

    pub fn t(&self) -> f64 {
        match self {
            WingSim::Small { state, .. } => state.t,
            WingSim::Large { state, .. } => state.t,
        }
    }

    pub fn hinge_state(&self) -> HingeState {
        match self {
            WingSim::Small { state, .. } => state.hinge,
            WingSim::Large { state, .. } => state.hinge,
        }
    }

    /// Base reaction moment M_base (SPEC §6, §10).
    pub fn base_moment(&self) -> f64 {
        match self {
            WingSim::Small { integ, state, .. } => integ.model().base_moment(&state.q),
            WingSim::Large { integ, state, .. } => {
                integ.model().base_moment(&state.q, &state.frames)
            }
        }
    }

    pub fn clamp_moment(&self) -> f64 {
        match self {
            WingSim::Small { integ, state, .. } => integ.clamp_moment(state),
            WingSim::Large { integ, state, .. } => integ.clamp_moment(state),
        }
    }

    pub fn hinge_angle(&self) -> f64 {
        match self {
            WingSim::Small { integ, state, .. } => integ.model().hinge_angle(&state.q),
            WingSim::Large { integ, state, .. } => integ.model().hinge_angle(&state.q),
        }
    }

    /// Tip displacement across the (root's) span direction [m].
    pub fn tip_deflection(&self) -> f64 {
        match self {
            WingSim::Small { integ, state, .. } => integ.model().tip_deflection(&state.q),
            WingSim::Large { integ, state, .. } => state.q[integ.model().tip_dofs()[1]],
        }
    }

    /// Tip shortening along the span (0 for the small wing, whose points move only across it).
    pub fn tip_shortening(&self) -> f64 {
        match self {
            WingSim::Small { .. } => 0.0,
            WingSim::Large { integ, state, .. } => -state.q[integ.model().tip_dofs()[0]],
        }
    }

    /// Largest outer-fibre bending |σ| and its x.
    pub fn peak_stress(&self) -> (f64, f64) {
        match self {
            WingSim::Small { integ, state, .. } => integ.model().peak_stress(&state.q),
            WingSim::Large { integ, state, .. } => {
                integ.model().peak_stress(&state.q, &state.frames)
            }
        }
    }

    /// Bending moment at both ends of every element.
    pub fn element_end_moments(&self, out: &mut [f64]) {
        match self {
            WingSim::Small { integ, state, .. } => integ.model().element_end_moments(&state.q, out),
            WingSim::Large { integ, state, .. } => {
                integ
                    .model()
                    .element_end_moments(&state.q, &state.frames, out)
            }
        }
    }

    /// Node positions x along the span, and each element's outer-fibre stress per moment at
    /// its two ends.
    pub fn mesh(&self) -> (Vec<f64>, Vec<[f64; 2]>) {
        match self {
            WingSim::Small { integ, .. } => (
                integ.model().nodes_x.clone(),
                integ
                    .model()
                    .elements
                    .iter()
                    .map(|e| e.stress_per_moment)
                    .collect(),
            ),
            WingSim::Large { integ, .. } => (
                integ.model().nodes_x.clone(),
                integ
                    .model()
                    .elements
                    .iter()
                    .map(|e| e.stress_per_moment)
                    .collect(),
            ),
        }
    }

    pub fn angular_momentum(&self) -> f64 {
        match self {
            WingSim::Small { integ, state, .. } => integ.angular_momentum(state),
            WingSim::Large { integ, state, .. } => integ.angular_momentum(state),
        }
    }

    pub fn load_moment(&self) -> f64 {
        match self {
            WingSim::Small { integ, state, .. } => integ.load_moment(state),
            WingSim::Large { integ, state, .. } => integ.load_moment(state),
        }
    }

    /// Mass-proportional Rayleigh coefficient of the unbuckled state (its moment is a·H).
    pub fn mass_damping(&self) -> f64 {
        match self {
            WingSim::Small { integ, .. } => integ.model().damping[0].mass_coeff,
            WingSim::Large { integ, .. } => integ.model().damping[0].mass_coeff,
        }
    }

    /// The energy terms: (W_loads, T, U_beams, U_spring, D_damping, D_hinge).
    pub fn energies(&self) -> Energies {
        match self {
            WingSim::Small { integ, state, .. } => {
                let (ub, us) = integ.strain_energy(state);
                Energies {
                    work_of_loads: state.energy.work_of_loads,
                    kinetic: integ.kinetic_energy(state),
                    strain_beams: ub,
                    strain_spring: us,
                    damping_dissipation: state.energy.damping_dissipation,
                    hinge_dissipation: state.hinge_dissipation(integ.model()),
                    hinge_damping_dissipation: state.energy.hinge_damping_dissipation,
                    snap_dissipation: state.energy.snap_dissipation,
                    snap_shortfall: state.energy.snap_shortfall,
                }
            }
            WingSim::Large { integ, state, .. } => {
                let (ub, us) = integ.strain_energy(state);
                Energies {
                    work_of_loads: state.energy.work_of_loads + state.energy.work_of_root,
                    kinetic: integ.kinetic_energy(state),
                    strain_beams: ub,
                    strain_spring: us,
                    damping_dissipation: state.energy.damping_dissipation,
                    hinge_dissipation: integ.hinge_dissipation(state),
                    hinge_damping_dissipation: state.energy.hinge_damping_dissipation,
                    snap_dissipation: state.energy.snap_dissipation,
                    snap_shortfall: state.energy.snap_shortfall,
                }
            }
        }
    }

    /// Mean Newton iterations per step (1 for the small wing: one linear solve).
    pub fn newton_iterations_per_step(&self) -> f64 {
        match self {
            WingSim::Small { .. } => 1.0,
            WingSim::Large { state, .. } => {
                state.newton_iterations as f64 / state.steps.max(1) as f64
            }
        }
    }
}

/// Energy terms of the ledger; W = T + U_beams + U_spring + D_damping + D_hinge + D_snap
/// (the hinge dashpot's D_dashpot is the part of D_damping it names).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Energies {
    pub work_of_loads: f64,
    pub kinetic: f64,
    pub strain_beams: f64,
    pub strain_spring: f64,
    pub damping_dissipation: f64,
    pub hinge_dissipation: f64,
    #[serde(skip_serializing_if = "super::is_zero")]
    pub hinge_damping_dissipation: f64,
    #[serde(skip_serializing_if = "super::is_zero")]
    pub snap_dissipation: f64,
    /// Energy the snaps could not take (see `EnergyLedger::snap_shortfall`).
    #[serde(skip_serializing_if = "super::is_zero")]
    pub snap_shortfall: f64,
}

impl Energies {
    /// W − (T + U + D), relative to |W|.
    pub fn relative_residual(&self) -> f64 {
        (self.work_of_loads
            - (self.kinetic
                + self.strain_beams
                + self.strain_spring
                + self.damping_dissipation
                + self.hinge_dissipation
                + self.snap_dissipation))
            / self.work_of_loads.abs().max(1e-300)
    }
}

struct LargePointLoad<'a> {
    point: LargePoint,
    force: &'a dyn Fn(f64) -> f64,
}

impl super::large::LargeLoad for LargePointLoad<'_> {
    fn add(
        &mut self,
        t: f64,
        _: &CorotModel,
        q: &[f64],
        _: &[f64],
        f: &mut [f64],
        // a follower force turns with θ: ∂F/∂θ = F·(−cos θ, −sin θ); its (non-symmetric)
        // tangent is left to the Newton iterations
        _jac: Option<(&mut super::corot::Band5Full, f64, f64)>,
    ) {
        let force = (self.force)(t);
        self.point.add(q, f, force);
    }
}
