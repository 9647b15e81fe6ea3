//! The formulation seam: every beam theory of the vein implements [`Formulation`], and the
//! studies and the sandbox reach the wing only through it (as Rapier's solvers reach shapes only
//! through `Shape`). A formulation is the immutable model (mesh, matrices, factorisations); what
//! evolves (t, q, q̇, q̈, hinge state, ledger) is a [`WingData`], cloneable and serialisable, so a
//! run can be saved and resumed. Loads reach the wing through [`Load`]: they see material points
//! of the vein ([`VeinPoint`]) with their positions and velocities, and give forces (and, for an
//! implicit formulation, their tangents) in the wing frame.
//!
//! Frames: the **wing frame** has the root at its origin, x along the undeformed span at root
//! angle 0, z along the stroke axis (the hinge's fold axis in the plane), y = z × x. Root angle
//! ψ turns about z. The **root frame** turns with ψ.
//!
//! The registry [`build`] is the one place that maps a [`Deflection`] to its implementation; a new
//! beam theory is its own file plus one line there.

use super::hinge::{HingeState, WingCase};
use super::model::DampingSpec;
use super::newmark::{NewmarkScheme, StepReport, SwitchMode};
use super::params::WingParams;
use crate::error::Result;
use serde::{Deserialize, Serialize};

/// Which beam theory: the paper's small-deflection Euler–Bernoulli wing, the co-rotational
/// wing valid at any rotation in the stroke plane, or the spatial co-rotational vein (bending
/// both ways, torsion; docs §4.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Deflection {
    #[default]
    Small,
    Large,
    Spatial,
}

impl Deflection {
    /// Every formulation the registry builds, with its name.
    pub const ALL: [(Deflection, &'static str); 3] = [
        (Deflection::Small, "small"),
        (Deflection::Large, "large"),
        (Deflection::Spatial, "spatial"),
    ];
    /// The theory of the paper's studies when neither the option nor the wing file names one.
    pub const STUDY_DEFAULT: Deflection = Deflection::Small;
    /// The theory of scenes when neither the scene nor the wing file names one: strikes bend the
    /// wing far beyond the small-angle range.
    pub const SCENE_DEFAULT: Deflection = Deflection::Large;
    /// The theory of the studies that need sliding and large rotation (clearance, spin-up).
    pub const LARGE_ROTATION: Deflection = Deflection::Large;

    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(d, _)| *d == self)
            .map_or("?", |(_, n)| n)
    }

    /// The theory named `name`, or an error naming `source` and `field` and the known names.
    pub fn parse(source: &str, field: &str, name: &str) -> Result<Deflection> {
        Self::ALL
            .iter()
            .find(|(_, n)| *n == name)
            .map(|(d, _)| *d)
            .ok_or_else(|| {
                let known: Vec<&str> = Self::ALL.iter().map(|(_, n)| *n).collect();
                crate::Error::invalid(
                    source,
                    field,
                    format!("unknown beam theory `{name}`; known: {}", known.join(", ")),
                )
            })
    }

    /// The option, else the wing file's, else `default`.
    pub fn resolve(option: Option<Deflection>, wing: &WingParams, default: Deflection) -> Self {
        option.or(wing.deflection).unwrap_or(default)
    }
}

/// How a point force turns: fixed in the wing frame (the paper's pulse), or with the loaded
/// section.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LoadDirection {
    #[default]
    Dead,
    Follower,
}

/// Everything that sets up a formulation besides the wing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormulationSpec {
    pub case: WingCase,
    pub damping: DampingSpec,
    pub time_step_s: f64,
    pub switch: SwitchMode,
    /// Newmark parameters of a linear formulation.
    pub scheme: NewmarkScheme,
    /// HHT-α of a nonlinear formulation (0: average acceleration).
    pub hht_alpha: f64,
    pub track_energy: bool,
    /// Newton's tolerance on the residual relative to the largest force term (None: the
    /// formulation's own, 1e-8).
    pub newton_tolerance: Option<f64>,
}

impl FormulationSpec {
    /// Average acceleration, end-of-step switching, the wing's damping, energy tracked.
    pub fn new(wing: &WingParams, case: WingCase, time_step_s: f64) -> Self {
        FormulationSpec {
            case,
            damping: DampingSpec::of_wing(wing),
            time_step_s,
            switch: SwitchMode::EndOfStep,
            scheme: NewmarkScheme::default(),
            hht_alpha: 0.0,
            track_energy: true,
            newton_tolerance: None,
        }
    }

    /// An undamped set-up for statics and modes (the time step is not used).
    pub fn undamped(case: WingCase) -> Self {
        FormulationSpec {
            case,
            damping: DampingSpec::Coefficients(super::model::Rayleigh::NONE),
            time_step_s: 1.0,
            switch: SwitchMode::EndOfStep,
            scheme: NewmarkScheme::default(),
            hht_alpha: 0.0,
            track_energy: false,
            newton_tolerance: None,
        }
    }
}

/// What a formulation can do and where it stops being honest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormulationInfo {
    pub deflection: Deflection,
    /// Material points move only across the span (no sliding off an obstacle, no follower
    /// loads); forces along the span go to the root.
    pub transverse_only: bool,
    /// Each step solves its equations by Newton (iterations per step are reported).
    pub iterative: bool,
    /// Loads are taken at the step's predictor (explicit), so a stiff contact bounds the step;
    /// otherwise they enter Newton with their tangents.
    pub explicit_loads: bool,
    /// Tip deflection (fraction of the span) and hinge angle [deg] beyond which the theory is
    /// no longer faithful (warnings); none where it holds at any rotation.
    pub tip_deflection_limit: Option<f64>,
    pub hinge_angle_limit_deg: f64,
    /// A tip this many spans across the root's span direction has diverged numerically.
    pub diverged_tip_spans: f64,
    /// Obstacles within this fraction of the vein radius enter the step (0: touching only).
    pub contact_margin_frac: f64,
    /// Wall time of one step per element on the benchmark machine [s] (run estimates).
    pub step_cost_per_element_s: f64,
    /// Base angles of a static test above this [deg] leave the theory's range (None: any).
    pub static_angle_limit_deg: Option<f64>,
    /// Whether `step_span` takes a step of any length up to `time_step()` (else only that).
    pub any_step_length: bool,
    /// Whether the formulation takes grounded point springs (`PointSpring`).
    pub point_springs: bool,
}

/// The mesh every formulation shares: nodes along the span, per element its outer-fibre
/// stress per bending moment at both ends and its mass, and the hinge node.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub nodes_x: Vec<f64>,
    /// Each element's start x and length [m].
    pub element_x0: Vec<f64>,
    pub element_length: Vec<f64>,
    pub stress_per_moment: Vec<[f64; 2]>,
    pub element_mass_kg: Vec<f64>,
    pub hinge_node: Option<usize>,
    pub length_m: f64,
}

impl Mesh {
    pub fn elements(&self) -> usize {
        self.nodes_x.len() - 1
    }
    /// The vein point at material coordinate x (clamped to the span): the element holding it
    /// and the place in it (the element to the left of a node).
    pub fn point_at(&self, x: f64) -> VeinPoint {
        let x = if x.is_finite() {
            x.clamp(0.0, self.length_m)
        } else {
            0.0
        };
        let n_el = self.elements();
        let e = match self.nodes_x.binary_search_by(|p| p.total_cmp(&x)) {
            Ok(j) => j.saturating_sub(1).min(n_el - 1),
            Err(j) => (j.max(1) - 1).min(n_el - 1),
        };
        VeinPoint {
            segment: e,
            xi: ((x - self.element_x0[e]) / self.element_length[e]).clamp(0.0, 1.0),
        }
    }
    /// Material coordinate of a vein point.
    pub fn x_of(&self, p: VeinPoint) -> f64 {
        let (a, b) = (self.nodes_x[p.segment], self.nodes_x[p.segment + 1]);
        (1.0 - p.xi) * a + p.xi * b
    }
    /// The lightest element [kg].
    pub fn min_element_mass_kg(&self) -> f64 {
        self.element_mass_kg
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

/// A material point of the vein: on element `segment` (between nodes `segment` and
/// `segment + 1`), at ξ ∈ [0, 1] along it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VeinPoint {
    pub segment: usize,
    pub xi: f64,
}

/// Position [m] and velocity [m/s] of a vein point in the wing frame, and its section's unit
/// normal (the direction of +w of the section, turned with it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointKinematics {
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub normal: [f64; 3],
}

/// What a load sees of the wing while it is evaluated: the time, the points of the vein, and
/// where its forces go.
pub trait LoadContext {
    fn t(&self) -> f64;
    fn point(&self, p: VeinPoint) -> PointKinematics;
    /// Adds force `f` [N] (wing frame) at `p`. A component the formulation cannot carry (along
    /// the span or the stroke axis, for a transverse-only wing) is carried by the root.
    fn add_force(&mut self, p: VeinPoint, f: [f64; 3]);
    /// Whether the formulation takes tangents now (Newton's Jacobian is being built).
    fn wants_tangent(&self) -> bool;
    /// The tangent of a force added at `p`: ∂f/∂x (position) and ∂f/∂v (velocity), wing frame,
    /// `[row][column]`.
    fn add_tangent(&mut self, p: VeinPoint, dfdx: &[[f64; 3]; 3], dfdv: &[[f64; 3]; 3]);
}

/// A load on the wing, evaluated by the formulation at each trial configuration of a step
/// (at the predictor for an explicit formulation, at each Newton iterate for an implicit one;
/// the last evaluation of a step is at the accepted state).
pub trait Load {
    fn add(&mut self, ctx: &mut dyn LoadContext);
    /// The deepest signed penetration [m] of each obstacle the load can touch at the context's
    /// configuration (< 0: apart; `f64::NEG_INFINITY`: out of reach), in an order fixed for the
    /// load's lifetime, for the location of contact onsets (docs §2.12). The context takes no
    /// forces here. None by default.
    fn contact_depths(&mut self, ctx: &mut dyn LoadContext, out: &mut Vec<f64>) {
        let _ = (ctx, out);
    }
}

/// No load.
pub struct NoLoad;

impl Load for NoLoad {
    fn add(&mut self, _: &mut dyn LoadContext) {}
}

/// A point force at `point` whose magnitude is `force(t)`: along `direction` of the wing frame
/// (dead), or along the loaded section's normal (follower, magnitude along +w).
pub struct PointForce<'a> {
    pub point: VeinPoint,
    pub direction: LoadDirection,
    pub force: &'a dyn Fn(f64) -> f64,
}

impl Load for PointForce<'_> {
    fn add(&mut self, ctx: &mut dyn LoadContext) {
        let f = (self.force)(ctx.t());
        let v = match self.direction {
            LoadDirection::Dead => [0.0, f, 0.0],
            LoadDirection::Follower => {
                let n = ctx.point(self.point).normal;
                [f * n[0], f * n[1], f * n[2]]
            }
        };
        ctx.add_force(self.point, v);
    }
}

/// The root at one instant: the stroke angle ψ about the stroke axis [rad], its rate [rad/s]
/// and acceleration [rad/s²]; and, for a 3D stroke (docs §5.13), the deviation θ out of the
/// stroke plane and the pitch α about the span, each (angle, rate, acceleration). The root's
/// rotation is R = R_z(ψ)·R_y(−θ)·R_x(α) (stroke, deviation, pitch: z–y′–x″ Euler angles):
/// θ > 0 lifts the span towards the stroke axis; α turns right-handed about the span.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RootPose {
    pub angle: f64,
    pub rate: f64,
    pub acc: f64,
    #[serde(default)]
    pub deviation: [f64; 3],
    #[serde(default)]
    pub pitch: [f64; 3],
    /// The frame that carries the stroke (a free rigid body's), when it moves.
    #[serde(default)]
    pub carrier: Option<Carrier>,
}

/// A spatial vein's outputs in the root frame (x along the span at rest, z along the stroke
/// axis, y = z × x; turning with the root's stroke, deviation and pitch).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SpatialOutputs {
    /// The tip's position [m].
    pub tip_position_m: [f64; 3],
    /// The tip section's twist about the span, the x component of log(R₀ᵀR_tip) [rad].
    pub tip_twist_rad: f64,
    /// The section moment at the root, M_base [N m] (z: the planar wing's).
    pub base_moment_nm: [f64; 3],
    /// The clamp's force on the wing [N].
    pub root_force_n: [f64; 3],
    /// The largest von Mises stress √(σ² + 3τ²) over the element ends [Pa] and where [m].
    pub peak_von_mises: (f64, f64),
}

/// A moving frame that carries the stroke (a free rigid body): its rotation B since the start,
/// spin ω_B and spin rate ω̇_B, and the root's translational acceleration a₀, all in the wing's
/// inertial frame [rad/s, rad/s², m/s²]. The root's rotation is then B·R_stroke.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Carrier {
    pub rotation: [[f64; 3]; 3],
    pub omega: [f64; 3],
    pub omega_dot: [f64; 3],
    pub root_acceleration: [f64; 3],
}

/// A root rotation in 3D: R (root frame → wing frame), the spin ω and its rate ω̇ (wing
/// frame) [rad/s, rad/s²]; and the root's translational acceleration a₀ [m/s²] (the wing's
/// frame translates with the root: its nodes take the d'Alembert load −M·a₀).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RootAttitude {
    pub rotation: [[f64; 3]; 3],
    pub omega: [f64; 3],
    pub omega_dot: [f64; 3],
    #[serde(default)]
    pub acceleration: [f64; 3],
}

impl RootPose {
    pub const REST: RootPose = RootPose::planar(0.0, 0.0, 0.0);

    /// A turn about the stroke axis only.
    pub const fn planar(angle: f64, rate: f64, acc: f64) -> RootPose {
        RootPose {
            angle,
            rate,
            acc,
            deviation: [0.0; 3],
            pitch: [0.0; 3],
            carrier: None,
        }
    }

    /// Whether the root turns about the stroke axis only (θ and α and their rates zero, no
    /// moving carrier).
    pub fn is_planar(&self) -> bool {
        self.deviation == [0.0; 3] && self.pitch == [0.0; 3] && self.carrier.is_none()
    }

    /// R, ω, ω̇ of R = R_z(ψ)R_y(−θ)R_x(α): ω = ψ̇ e_z + θ̇ a_θ + α̇ a_α with the axes
    /// a_θ = −R_z(ψ)e_y and a_α = R_z(ψ)R_y(−θ)e_x (the span); ω̇ adds ψ̈e_z + θ̈a_θ + α̈a_α and
    /// the turning of the axes, ψ̇e_z × θ̇a_θ + (ψ̇e_z + θ̇a_θ) × α̇a_α.
    pub fn attitude(&self) -> RootAttitude {
        use super::rotation::{add, cross, exp_so3, mat_mul, mat_vec, scale};
        let [th, th_d, th_dd] = self.deviation;
        let [al, al_d, al_dd] = self.pitch;
        let rz = exp_so3([0.0, 0.0, self.angle]);
        let rzy = mat_mul(&rz, &exp_so3([0.0, -th, 0.0]));
        let rotation = mat_mul(&rzy, &exp_so3([al, 0.0, 0.0]));
        let ez = [0.0, 0.0, 1.0];
        let a_th = mat_vec(&rz, [0.0, -1.0, 0.0]);
        let a_al = mat_vec(&rzy, [1.0, 0.0, 0.0]);
        let w_z = scale(self.rate, ez);
        let w_zy = add(w_z, scale(th_d, a_th));
        let omega = add(w_zy, scale(al_d, a_al));
        let omega_dot = add(
            add(scale(self.acc, ez), scale(th_dd, a_th)),
            add(
                scale(al_dd, a_al),
                add(
                    cross(w_z, scale(th_d, a_th)),
                    cross(w_zy, scale(al_d, a_al)),
                ),
            ),
        );
        let stroke = RootAttitude {
            rotation,
            omega,
            omega_dot,
            acceleration: [0.0; 3],
        };
        match &self.carrier {
            None => stroke,
            Some(c) => c.carry(&stroke),
        }
    }
}

impl Carrier {
    /// The attitude B·R of a stroke attitude R carried by this frame: ω = ω_B + Bω_R,
    /// ω̇ = ω̇_B + ω_B × Bω_R + Bω̇_R, and the carrier's root acceleration.
    pub fn carry(&self, s: &RootAttitude) -> RootAttitude {
        use super::rotation::{add, cross, mat_mul, mat_vec};
        let w_r = mat_vec(&self.rotation, s.omega);
        RootAttitude {
            rotation: mat_mul(&self.rotation, &s.rotation),
            omega: add(self.omega, w_r),
            omega_dot: add(
                add(self.omega_dot, cross(self.omega, w_r)),
                mat_vec(&self.rotation, s.omega_dot),
            ),
            acceleration: self.root_acceleration,
        }
    }
}

/// Refuses a root pose out of the stroke plane for a formulation that bends in it only.
pub fn require_planar_root(pose: &RootPose, t: f64, theory: &str) -> Result<()> {
    if pose.is_planar() {
        return Ok(());
    }
    Err(crate::Error::invalid(
        format!("the {theory} wing"),
        "kinematics",
        format!("the root deviates, pitches or rides a turning body at t = {t:e} s (θ = {:e}, α = {:e} rad): a planar wing turns about the stroke axis only; use deflection = \"spatial\"", pose.deviation[0], pose.pitch[0]),
    ))
}

/// The root's motion over time.
pub trait RootMotion {
    fn at(&self, t: f64) -> RootPose;
}

/// (ψ, ψ̇, ψ̈) of the root at t: the integrators' form of a root motion.
pub(crate) fn root_triple(root: &dyn RootMotion) -> impl Fn(f64) -> [f64; 3] + '_ {
    move |t| {
        let p = root.at(t);
        [p.angle, p.rate, p.acc]
    }
}

/// The root's attitude at t: the spatial integrator's form of a root motion.
pub(crate) fn root_attitude(root: &dyn RootMotion) -> impl Fn(f64) -> RootAttitude + '_ {
    move |t| root.at(t).attitude()
}

impl<F: Fn(f64) -> RootPose> RootMotion for F {
    fn at(&self, t: f64) -> RootPose {
        self(t)
    }
}

/// The root held at rest.
pub fn root_at_rest(_t: f64) -> RootPose {
    RootPose::REST
}

/// A grounded spring at material coordinate `x_m` across the span, fixed in the lab: it pulls
/// the vein point towards the lab point the undeformed wing's point x had at root angle 0, with
/// stiffness k [N/m], also in the stiffness-proportional damping (a support that rings damped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointSpring {
    pub x_m: f64,
    pub stiffness_n_per_m: f64,
}

/// A frictionless rigid point support fixed in the wing frame at (x, 0): the vein cannot pass
/// it towards +w; it pushes, never pulls, and the vein may slide along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointSupport {
    pub x_m: f64,
}

/// A static equilibrium's reading of its support.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportReading {
    /// Force the support measures [N] (≥ 0).
    pub force_n: f64,
    pub hinge_angle_rad: f64,
    /// The vein would pull away from the support (the force is clipped to 0).
    pub lift_off: bool,
    /// The vein slid past the support off its tip: no equilibrium in contact.
    pub slipped_off: bool,
}

/// The kind of a linear mode of the straight vein, by the DOFs that carry most of its energy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModeKind {
    /// Bending in the x–y plane (about z, the stroke axis; the paper's), in the x–z plane
    /// (about y).
    BendingZ,
    BendingY,
    Torsion,
    Axial,
}

impl ModeKind {
    pub fn name(self) -> &'static str {
        match self {
            ModeKind::BendingZ => "bending-z",
            ModeKind::BendingY => "bending-y",
            ModeKind::Torsion => "torsion",
            ModeKind::Axial => "axial",
        }
    }
}

/// A linear vibration mode about the undeformed wing: its frequency, kind, and each node's
/// displacement along the kind's coordinate (the root's included): across the span in the
/// stroke plane (bending-z), along the stroke axis (bending-y), the twist [rad] (torsion),
/// along the span (axial).
#[derive(Debug, Clone, PartialEq)]
pub struct NodalMode {
    pub frequency_hz: f64,
    pub kind: ModeKind,
    pub transverse: Vec<f64>,
}

/// A node's pose in the wing frame: its position [m] and its section's orientation (a unit
/// quaternion w, x, y, z taking the root frame at ψ = 0 to the section's frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodePose {
    pub position: [f64; 3],
    pub orientation: [f64; 4],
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
    /// The part of `work_of_loads` the root did through its prescribed motion (an
    /// inertial-frame formulation), and T + U at the start (the ledger counts from there).
    #[serde(skip)]
    pub work_of_root: f64,
    #[serde(skip)]
    pub initial_energy: f64,
}

impl Energies {
    /// W + E₀ − (T + U + D).
    pub fn residual(&self) -> f64 {
        self.work_of_loads + self.initial_energy
            - (self.kinetic
                + self.strain_beams
                + self.strain_spring
                + self.damping_dissipation
                + self.hinge_dissipation
                + self.snap_dissipation)
    }
    /// W − (T + U + D), relative to |W| (a run from rest).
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

/// The evolving state of a wing, of whichever formulation made it (the one that made it reads
/// it; another refuses it).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum WingData {
    Small(Box<super::small_wing::SmallData>),
    Large(Box<super::large::LargeState>),
    Spatial(Box<super::spatial_dynamics::SpatialState>),
}

/// A beam theory of the vein (see the module's text).
pub trait Formulation: Send + Sync + std::fmt::Debug {
    fn info(&self) -> &FormulationInfo;
    fn mesh(&self) -> &Mesh;
    fn params(&self) -> &WingParams;
    fn time_step(&self) -> f64;
    /// Mass-proportional Rayleigh coefficient of the unbuckled state (its moment is a·H).
    fn mass_damping(&self) -> f64;

    /// The wing at rest relative to its root at t = 0 (the root at `root`; turning, the wing
    /// turns rigidly with it), q̈ from equilibrium under `load`.
    fn rest_state(&self, root: RootPose, load: &mut dyn Load) -> Result<WingData>;
    /// Refuses a state that this formulation did not make (another theory, another mesh): a
    /// restored checkpoint is checked so.
    fn accepts(&self, d: &WingData) -> Result<()>;
    /// One step t → t + h; returns the hinge events of the step.
    fn step(
        &self,
        d: &mut WingData,
        root: &dyn RootMotion,
        load: &mut dyn Load,
    ) -> Result<StepReport>;
    /// One step t → t + h taken as `pieces` equal steps where the formulation can (an
    /// implicit one: a stiff contact resolved in time); others take one step.
    fn step_in_pieces(
        &self,
        d: &mut WingData,
        root: &dyn RootMotion,
        load: &mut dyn Load,
        pieces: u32,
    ) -> Result<StepReport> {
        let _ = pieces;
        self.step(d, root, load)
    }
    /// One step t → t + span (0 < span ≤ h) in `pieces` equal steps, for a formulation with
    /// `info().any_step_length`; the others take only span = h.
    fn step_span(
        &self,
        d: &mut WingData,
        root: &dyn RootMotion,
        load: &mut dyn Load,
        span_s: f64,
        pieces: u32,
    ) -> Result<StepReport> {
        if span_s != self.time_step() {
            return Err(crate::Error::Other(format!(
                "the {} wing steps only by its time step {:e} s, not {span_s:e} s",
                self.info().deflection.name(),
                self.time_step()
            )));
        }
        self.step_in_pieces(d, root, load, pieces)
    }
    /// The work the loads did on the wing over the last step [J] (0 without energy tracking).
    fn last_step_load_work(&self, d: &WingData) -> f64;

    /// Node positions in the wing frame [m], of the state (root at `root`) or of the step's
    /// predictor at t + h (root at `root`, then).
    fn node_positions(
        &self,
        d: &mut WingData,
        root: &RootPose,
        predicted: bool,
        out: &mut Vec<[f64; 3]>,
    );
    /// Node positions in the root frame of the state [m] (root at `root`).
    fn root_frame_node_positions(&self, d: &WingData, root: &RootPose) -> Vec<[f64; 3]>;
    /// Node poses (positions and section orientations) in the wing frame.
    fn node_poses(&self, d: &WingData, root: &RootPose) -> Vec<NodePose>;

    fn t(&self, d: &WingData) -> f64;
    fn hinge_state(&self, d: &WingData) -> HingeState;
    /// Base reaction moment M_base = E₁I₁κ(0⁺) [N m].
    fn base_moment(&self, d: &WingData) -> f64;
    /// The clamp's reaction moment on the wing about the stroke axis [N m].
    fn clamp_moment(&self, d: &WingData) -> f64;
    /// What the wing's root exchanges with what carries it: the clamp's force [N] and moment
    /// about the root [N m] on the wing, with the damping forces whose reference is the root's
    /// rigid motion; wing frame; where the formulation resolves them in 3D (the spatial vein).
    fn root_reaction(&self, _d: &WingData) -> Option<[f64; 6]> {
        None
    }
    /// The spatial vein's peak von Mises stress and where [Pa, m] (None for a planar
    /// formulation).
    fn peak_von_mises(&self, _d: &WingData) -> Option<(f64, f64)> {
        None
    }
    /// The spatial vein's 3D outputs in the root frame (None for a planar formulation).
    fn spatial_outputs(&self, _d: &WingData, _root: &RootPose) -> Option<SpatialOutputs> {
        None
    }
    /// The wing's linear momentum [kg m/s] and angular momentum about the root [kg m²/s] in
    /// the wing's frame, its root moving at `root_velocity` [m/s] (the spatial vein).
    fn wing_momenta(&self, _d: &WingData, _root_velocity: [f64; 3]) -> Option<[[f64; 3]; 2]> {
        None
    }
    /// Hinge angle θ = θ⁻ − θ⁺ [rad].
    fn hinge_angle(&self, d: &WingData) -> f64;
    /// Tip displacement in the root frame [m]: along the span, across it, along the axis.
    fn tip_displacement(&self, d: &WingData, root: &RootPose) -> [f64; 3];
    /// The tip section's rotation in the root frame about the stroke axis [rad].
    fn tip_rotation(&self, d: &WingData, root: &RootPose) -> f64;
    /// Largest outer-fibre bending |σ| [Pa] and its x [m].
    fn peak_stress(&self, d: &WingData) -> (f64, f64);
    /// M_base and the peak stress together (one pass where the formulation can).
    fn base_moment_and_peak_stress(&self, d: &WingData) -> (f64, (f64, f64)) {
        (self.base_moment(d), self.peak_stress(d))
    }
    /// Bending moment at both ends of every element: out[2e], out[2e + 1].
    fn element_end_moments(&self, d: &WingData, out: &mut [f64]);
    /// Angular momentum about the root and the moment of the last load about it.
    fn angular_momentum(&self, d: &WingData) -> f64;
    fn load_moment(&self, d: &WingData) -> f64;
    fn energies(&self, d: &WingData) -> Energies;
    /// Mean Newton iterations per step (1 for one linear solve).
    fn newton_iterations_per_step(&self, d: &WingData) -> f64;
    /// Where a run whose largest |tip deflection| [m] and |hinge angle| [rad] were these has
    /// left the range in which the theory is faithful (one sentence each).
    fn range_warnings(&self, max_tip_deflection_m: f64, max_hinge_angle_rad: f64) -> Vec<String>;

    /// The lowest linear modes about the undeformed wing in hinge state `s` (bending, and axial
    /// where the theory has it), ascending.
    fn linear_modes(&self, s: HingeState, count: usize) -> Result<Vec<NodalMode>>;
    /// Their frequencies only [Hz].
    fn natural_frequencies_hz(&self, s: HingeState, count: usize) -> Result<Vec<f64>>;
    /// Static equilibrium of the clamped wing at rest in hinge state `s` under dead forces
    /// (x [m], force [N] in the wing frame).
    fn static_dead_load(&self, s: HingeState, forces: &[(f64, [f64; 3])]) -> Result<WingData>;
    /// The linear compliance at x of the clamped wing in hinge state `s` for a unit force along
    /// +w: (deflection [m/N], hinge angle [rad/N]).
    fn point_compliance(&self, s: HingeState, x_m: f64) -> Result<(f64, f64)>;
    /// A shape for [`support_equilibrium`](Self::support_equilibrium) to start from: the wing
    /// at rest.
    fn static_shape(&self) -> Result<WingData>;
    /// Static equilibrium with the root turned to ψ against `support`, hinge in state `s`,
    /// from the shape in `shape` (updated in place).
    fn support_equilibrium(
        &self,
        shape: &mut WingData,
        psi: f64,
        s: HingeState,
        support: PointSupport,
    ) -> Result<SupportReading>;
    /// The formulation with grounded point springs added and time step `time_step_s` (only
    /// where `info().point_springs`).
    fn with_point_springs(
        &self,
        springs: &[PointSpring],
        time_step_s: f64,
    ) -> Result<Box<dyn Formulation>>;
    /// The force spring `i` exerts on the vein towards −w, its damper's included [N].
    fn point_spring_force(&self, d: &WingData, root: &RootPose, i: usize) -> Result<f64>;
}

/// The registry: the formulation of theory `d` for `wing`.
pub fn build(
    d: Deflection,
    wing: &WingParams,
    spec: &FormulationSpec,
) -> Result<Box<dyn Formulation>> {
    Ok(match d {
        Deflection::Small => Box::new(super::small_wing::SmallWing::new(wing, spec)?),
        Deflection::Large => Box::new(super::large_wing::LargeWing::new(wing, spec)?),
        Deflection::Spatial => Box::new(super::spatial_wing::SpatialWing::new(wing, spec)?),
    })
}

/// What theory `d` can do (without building it).
pub fn info(d: Deflection) -> FormulationInfo {
    match d {
        Deflection::Small => super::small_wing::INFO,
        Deflection::Large => super::large_wing::INFO,
        Deflection::Spatial => super::spatial_wing::INFO,
    }
}

/// The formulation refusing a state that another made.
pub(crate) fn foreign_state(expected: &str) -> crate::Error {
    crate::Error::invalid(
        "wing state",
        "formulation",
        format!("this state was made by another beam theory than `{expected}`"),
    )
}

/// Rotation of (a, b) by angle ψ given as (cos ψ, sin ψ).
#[inline]
pub(crate) fn rotate(c: f64, s: f64, a: f64, b: f64) -> (f64, f64) {
    (a * c - b * s, a * s + b * c)
}

/// The unit quaternion of a rotation by `angle` about z.
pub(crate) fn about_z(angle: f64) -> [f64; 4] {
    let (s, c) = (0.5 * angle).sin_cos();
    [c, 0.0, 0.0, s]
}
