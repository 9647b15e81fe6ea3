//! The spatial wing behind the formulation seam (`deflection = "spatial"`, docs §4.5): the 3D
//! co-rotational vein of `spatial` integrated by `spatial_dynamics`, its root turning about the
//! stroke axis as the planar wings' do. Loads reach it in 3D: nothing is carried by the root.
//! Scalar outputs of the seam are the stroke plane's (moments about z, the tip across the span
//! in the plane); the 3D ones are on [`SpatialDynamics`].

use super::formulation::{
    foreign_state, Energies, Formulation, FormulationInfo, FormulationSpec, Load, LoadContext,
    Mesh, ModeKind, NodalMode, NodePose, PointKinematics, PointSpring, PointSupport, RootMotion,
    RootPose, SpatialOutputs, SupportReading, VeinPoint, WingData,
};
use super::hinge::HingeState;
use super::newmark::StepReport;
use super::params::WingParams;
use super::rotation::{mat_t_vec, quat_of, V3};
use super::spatial::SpatialVein;
use super::spatial_dynamics::{SpatialDynamics, SpatialLoad, SpatialLoadInput, SpatialState};
use crate::error::{Error, Result};

/// Poisson's ratio of the vein's cuticle where the wing file gives none: G = E/(2(1 + ν)).
pub const DEFAULT_POISSON_RATIO: f64 = 0.3;

/// What the spatial wing can do.
pub const INFO: FormulationInfo = FormulationInfo {
    deflection: super::formulation::Deflection::Spatial,
    transverse_only: false,
    iterative: true,
    explicit_loads: false,
    tip_deflection_limit: None,
    hinge_angle_limit_deg: super::large_wing::LARGE_HINGE_ANGLE_LIMIT_DEG,
    diverged_tip_spans: 1.5,
    contact_margin_frac: 0.5,
    step_cost_per_element_s: 25e-6,
    static_angle_limit_deg: None,
    any_step_length: true,
    point_springs: false,
};

/// The spatial formulation.
#[derive(Debug, Clone)]
pub struct SpatialWing {
    dynamics: SpatialDynamics,
    params: WingParams,
    info: FormulationInfo,
    mesh: Mesh,
}

impl SpatialWing {
    pub fn new(wing: &WingParams, spec: &FormulationSpec) -> Result<Self> {
        wing.validate(&wing.name)?;
        for (field, b) in [("beam1", &wing.beam1), ("beam2", &wing.beam2)] {
            if !b.is_uniform() {
                return Err(Error::invalid(
                    &wing.name,
                    field,
                    "the spatial wing is built for uniform beams only and this one tapers; use `large`",
                ));
            }
        }
        let dynamics = SpatialDynamics::new(wing, spec, DEFAULT_POISSON_RATIO)?;
        // the planar wings' mesh: the same split, stress factors and masses
        let planar = super::corot::CorotModel::with_damping(
            wing,
            spec.case,
            super::model::DampingSpec::Coefficients(super::model::Rayleigh::NONE),
        )?;
        let mesh = Mesh {
            nodes_x: planar.nodes_x.clone(),
            element_x0: planar.elements.iter().map(|e| e.x0).collect(),
            element_length: planar.elements.iter().map(|e| e.l0).collect(),
            stress_per_moment: planar
                .elements
                .iter()
                .map(|e| e.stress_per_moment)
                .collect(),
            element_mass_kg: planar.elements.iter().map(|e| e.rho_a * e.l0).collect(),
            hinge_node: planar.hinge.map(|h| h.node),
            length_m: wing.total_length_m(),
        };
        Ok(SpatialWing {
            dynamics,
            params: wing.clone(),
            info: INFO,
            mesh,
        })
    }

    /// The integrator and its 3D outputs (tip position, base moment vector, …).
    pub fn dynamics(&self) -> &SpatialDynamics {
        &self.dynamics
    }

    /// The state behind a seam state made by this formulation.
    pub fn state<'a>(&self, d: &'a WingData) -> Result<&'a SpatialState> {
        match d {
            WingData::Spatial(s) => Ok(s),
            _ => Err(foreign_state("spatial")),
        }
    }

    fn data<'a>(&self, d: &'a WingData) -> &'a SpatialState {
        match d {
            WingData::Spatial(s) => s,
            _ => panic!("{}", foreign_state("spatial")),
        }
    }

    fn data_mut<'a>(&self, d: &'a mut WingData) -> Result<&'a mut SpatialState> {
        match d {
            WingData::Spatial(s) => Ok(s),
            _ => Err(foreign_state("spatial")),
        }
    }

    /// The vein in hinge state `s` (its fold stiffness), undamped, for statics and modes.
    fn vein_in(&self, s: HingeState) -> SpatialVein {
        SpatialVein::of_wing(
            &self.params,
            self.dynamics.law_case(),
            s,
            DEFAULT_POISSON_RATIO,
        )
    }

    fn not_built(&self, what: &str) -> Error {
        Error::invalid(
            "spatial wing",
            "deflection",
            format!("{what} is not built for the spatial wing yet; use `large`"),
        )
    }
}

/// A load of the seam as a load of the spatial integrator.
struct Adapter<'a> {
    load: &'a mut dyn Load,
}

impl SpatialLoad for Adapter<'_> {
    fn add(&mut self, input: SpatialLoadInput<'_>) {
        let mut ctx = SpatialContext { input };
        self.load.add(&mut ctx);
    }
}

struct SpatialContext<'a> {
    input: SpatialLoadInput<'a>,
}

impl SpatialContext<'_> {
    fn node_vel(&self, j: usize) -> V3 {
        let o = self.input.pos[j];
        [
            self.input.vel[o],
            self.input.vel[o + 1],
            self.input.vel[o + 2],
        ]
    }
}

impl LoadContext for SpatialContext<'_> {
    fn t(&self) -> f64 {
        self.input.t
    }
    /// Linear between the element's nodes, as the planar large wing; the normal is the nearer
    /// section's y axis.
    fn point(&self, p: VeinPoint) -> PointKinematics {
        let (a, b) = (p.segment, p.segment + 1);
        let (wa, wb) = (1.0 - p.xi, p.xi);
        let (xa, xb) = (self.input.x[a], self.input.x[b]);
        let (va, vb) = (self.node_vel(a), self.node_vel(b));
        let r = &self.input.r[if p.xi < 0.5 { a } else { b }];
        PointKinematics {
            position: std::array::from_fn(|k| wa * xa[k] + wb * xb[k]),
            velocity: std::array::from_fn(|k| wa * va[k] + wb * vb[k]),
            normal: [r[0][1], r[1][1], r[2][1]],
        }
    }
    fn add_force(&mut self, p: VeinPoint, f: [f64; 3]) {
        let (a, b) = (p.segment, p.segment + 1);
        for (j, w) in [(a, 1.0 - p.xi), (b, p.xi)] {
            let o = self.input.pos[j];
            for (k, fk) in f.iter().enumerate() {
                self.input.f[o + k] += w * fk;
            }
        }
    }
    fn wants_tangent(&self) -> bool {
        self.input.jac.is_some()
    }
    fn add_tangent(&mut self, p: VeinPoint, dfdx: &[[f64; 3]; 3], dfdv: &[[f64; 3]; 3]) {
        let (pa, pb) = (self.input.pos[p.segment], self.input.pos[p.segment + 1]);
        let Some((jm, cq, cv)) = self.input.jac.as_mut() else {
            return;
        };
        let (wa, wb) = (1.0 - p.xi, p.xi);
        let d: [usize; 6] = std::array::from_fn(|k| if k < 3 { pa + k } else { pb + k - 3 });
        let w = [wa, wa, wa, wb, wb, wb];
        let block: [[f64; 6]; 6] = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                -w[i] * w[j] * (*cq * dfdx[i % 3][j % 3] + *cv * dfdv[i % 3][j % 3])
            })
        });
        jm.add_block(&d, &block);
    }
}

impl Formulation for SpatialWing {
    fn info(&self) -> &FormulationInfo {
        &self.info
    }
    fn mesh(&self) -> &Mesh {
        &self.mesh
    }
    fn params(&self) -> &WingParams {
        &self.params
    }
    fn time_step(&self) -> f64 {
        self.dynamics.time_step()
    }
    fn mass_damping(&self) -> f64 {
        self.dynamics.rayleigh(HingeState::Intact).mass_coeff
    }

    fn rest_state(&self, root: RootPose, load: &mut dyn Load) -> Result<WingData> {
        let st = self
            .dynamics
            .rest_state(root.attitude(), &mut Adapter { load })?;
        Ok(WingData::Spatial(Box::new(st)))
    }

    fn accepts(&self, d: &WingData) -> Result<()> {
        match d {
            WingData::Spatial(s)
                if s.vel.len() == self.dynamics.n_dofs()
                    && s.x.len() == self.dynamics.vein.nodes() =>
            {
                Ok(())
            }
            _ => Err(foreign_state("spatial")),
        }
    }

    fn step(
        &self,
        d: &mut WingData,
        root: &dyn RootMotion,
        load: &mut dyn Load,
    ) -> Result<StepReport> {
        let st = self.data_mut(d)?;
        let r = super::formulation::root_attitude(root);
        self.dynamics.step(st, &r, &mut Adapter { load })
    }

    fn step_in_pieces(
        &self,
        d: &mut WingData,
        root: &dyn RootMotion,
        load: &mut dyn Load,
        pieces: u32,
    ) -> Result<StepReport> {
        self.step_span(d, root, load, self.time_step(), pieces)
    }

    fn step_span(
        &self,
        d: &mut WingData,
        root: &dyn RootMotion,
        load: &mut dyn Load,
        span_s: f64,
        pieces: u32,
    ) -> Result<StepReport> {
        let st = self.data_mut(d)?;
        let r = super::formulation::root_attitude(root);
        self.dynamics
            .step_span(st, span_s, &r, &mut Adapter { load }, pieces)
    }

    fn last_step_load_work(&self, d: &WingData) -> f64 {
        self.data(d).ledger.last_step_work_of_loads
    }

    fn node_positions(
        &self,
        d: &mut WingData,
        _root: &RootPose,
        predicted: bool,
        out: &mut Vec<[f64; 3]>,
    ) {
        out.clear();
        let st = self.data(d);
        if predicted {
            out.extend(self.dynamics.predicted_positions(st));
        } else {
            out.extend(st.x.iter().copied());
        }
    }

    fn root_frame_node_positions(&self, d: &WingData, root: &RootPose) -> Vec<[f64; 3]> {
        let r0 = root.attitude().rotation;
        self.data(d).x.iter().map(|x| mat_t_vec(&r0, *x)).collect()
    }

    fn node_poses(&self, d: &WingData, _root: &RootPose) -> Vec<NodePose> {
        let st = self.data(d);
        st.x.iter()
            .zip(&st.r)
            .map(|(x, r)| NodePose {
                position: *x,
                orientation: quat_of(r),
            })
            .collect()
    }

    fn t(&self, d: &WingData) -> f64 {
        self.data(d).t
    }
    fn hinge_state(&self, d: &WingData) -> HingeState {
        self.data(d).hinge
    }
    /// About the stroke plane's normal carried with the root's span, R_z(φ)R_y(−θ)e_z (the
    /// stroke axis e_z when the root does not deviate; a pitch does not turn it).
    fn base_moment(&self, d: &WingData) -> f64 {
        let st = self.data(d);
        let m = self.dynamics.base_moment(st);
        let n = self.dynamics.stroke_normal(st);
        m[0] * n[0] + m[1] * n[1] + m[2] * n[2]
    }
    fn clamp_moment(&self, d: &WingData) -> f64 {
        self.data(d).clamp_reaction[5]
    }
    fn root_reaction(&self, d: &WingData) -> Option<[f64; 6]> {
        Some(self.dynamics.carrier_reaction(self.data(d)))
    }
    fn peak_von_mises(&self, d: &WingData) -> Option<(f64, f64)> {
        Some(self.dynamics.peak_von_mises(self.data(d)))
    }
    fn spatial_outputs(&self, d: &WingData, root: &RootPose) -> Option<SpatialOutputs> {
        let (dy, st) = (&self.dynamics, self.data(d));
        let r0 = root.attitude().rotation;
        let f = &st.clamp_reaction;
        Some(SpatialOutputs {
            tip_position_m: dy.tip_position_in(st, &r0),
            tip_twist_rad: dy.tip_rotation_in(st, &r0)[0],
            base_moment_nm: mat_t_vec(&r0, dy.base_moment(st)),
            root_force_n: mat_t_vec(&r0, [f[0], f[1], f[2]]),
            peak_von_mises: dy.peak_von_mises(st),
        })
    }
    fn wing_momenta(&self, d: &WingData, root_velocity: [f64; 3]) -> Option<[[f64; 3]; 2]> {
        let (p, l) = self.dynamics.momenta(self.data(d), root_velocity);
        Some([p, l])
    }
    fn hinge_angle(&self, d: &WingData) -> f64 {
        self.dynamics.hinge_angle(self.data(d))
    }
    fn tip_displacement(&self, d: &WingData, root: &RootPose) -> [f64; 3] {
        let r0 = root.attitude().rotation;
        let tip = self.dynamics.tip_position_in(self.data(d), &r0);
        [tip[0] - self.mesh.length_m, tip[1], tip[2]]
    }
    fn tip_rotation(&self, d: &WingData, root: &RootPose) -> f64 {
        let r0 = root.attitude().rotation;
        self.dynamics.tip_rotation_in(self.data(d), &r0)[2]
    }
    fn peak_stress(&self, d: &WingData) -> (f64, f64) {
        self.dynamics.peak_stress(self.data(d))
    }
    fn element_end_moments(&self, d: &WingData, out: &mut [f64]) {
        self.dynamics.element_end_moments(self.data(d), out)
    }
    fn angular_momentum(&self, d: &WingData) -> f64 {
        self.dynamics.angular_momentum(self.data(d))[2]
    }
    fn load_moment(&self, d: &WingData) -> f64 {
        self.dynamics.load_moment(self.data(d))[2]
    }
    fn energies(&self, d: &WingData) -> Energies {
        let st = self.data(d);
        let [ub, us] = self.dynamics.strain_energy(st);
        Energies {
            work_of_loads: st.ledger.work_of_loads + st.ledger.work_of_root,
            kinetic: self.dynamics.kinetic_energy(st),
            strain_beams: ub,
            strain_spring: us,
            damping_dissipation: st.ledger.damping_dissipation,
            hinge_dissipation: self.dynamics.hinge_dissipation(st),
            hinge_damping_dissipation: st.ledger.hinge_damping_dissipation,
            snap_dissipation: 0.0,
            snap_shortfall: 0.0,
            work_of_root: st.ledger.work_of_root,
            initial_energy: st.initial_energy,
        }
    }
    fn newton_iterations_per_step(&self, d: &WingData) -> f64 {
        let st = self.data(d);
        st.newton_iterations as f64 / st.steps.max(1) as f64
    }
    fn range_warnings(&self, _max_tip_deflection_m: f64, max_hinge_angle_rad: f64) -> Vec<String> {
        let limit = super::large_wing::LARGE_HINGE_ANGLE_LIMIT_DEG;
        let hinge_deg = max_hinge_angle_rad.to_degrees();
        if hinge_deg > limit {
            vec![format!(
                "hinge angle reached {hinge_deg:.1} deg: the costal break's linear spring is extrapolated beyond {limit} deg"
            )]
        } else {
            vec![]
        }
    }

    /// The vein's modes of every kind, ascending.
    fn linear_modes(&self, s: HingeState, count: usize) -> Result<Vec<NodalMode>> {
        Ok(self
            .vein_in(s)
            .linear_modes_with_shapes(count)?
            .into_iter()
            .map(|(m, shape)| {
                let c = match m.kind {
                    ModeKind::BendingZ => 1,
                    ModeKind::BendingY => 2,
                    ModeKind::Torsion => 3,
                    ModeKind::Axial => 0,
                };
                NodalMode {
                    frequency_hz: m.frequency_hz,
                    kind: m.kind,
                    transverse: shape.iter().map(|u| u[c]).collect(),
                }
            })
            .collect())
    }
    fn natural_frequencies_hz(&self, s: HingeState, count: usize) -> Result<Vec<f64>> {
        Ok(self
            .vein_in(s)
            .linear_modes(count)?
            .iter()
            .map(|m| m.frequency_hz)
            .collect())
    }

    /// Dead forces at the tip only (the spatial statics take tip loads).
    fn static_dead_load(&self, s: HingeState, forces: &[(f64, [f64; 3])]) -> Result<WingData> {
        let l = self.mesh.length_m;
        let mut force = [0.0; 3];
        for (x, f) in forces {
            if (x - l).abs() > 1e-9 * l {
                return Err(self.not_built("a static force away from the tip"));
            }
            force = std::array::from_fn(|k| force[k] + f[k]);
        }
        let vein = self.vein_in(s);
        let shape = vein.static_tip_load(force, [0.0; 3], 20)?;
        let mut none = |_: f64, _: &mut [[V3; 2]]| {};
        let mut st = self
            .dynamics
            .rest_state(RootPose::REST.attitude(), &mut none)?;
        st.x = shape.x;
        st.r = shape.r;
        st.hinge = s;
        Ok(WingData::Spatial(Box::new(st)))
    }

    fn point_compliance(&self, s: HingeState, x_m: f64) -> Result<(f64, f64)> {
        let l = self.mesh.length_m;
        if (x_m - l).abs() > 1e-9 * l {
            return Err(self.not_built("a compliance away from the tip"));
        }
        // a force small enough to be linear: 1e-9 of EI/L²
        let vein = self.vein_in(s);
        let p = 1e-9 * self.params.beam1.ei() / (l * l);
        let shape = vein.static_tip_load([0.0, p, 0.0], [0.0; 3], 1)?;
        let tip = shape.x[shape.x.len() - 1];
        Ok((tip[1] / p, vein.hinge_angle(&shape) / p))
    }

    fn static_shape(&self) -> Result<WingData> {
        Err(self.not_built("a static support"))
    }

    fn support_equilibrium(
        &self,
        _shape: &mut WingData,
        _psi: f64,
        _s: HingeState,
        _support: PointSupport,
    ) -> Result<SupportReading> {
        Err(self.not_built("a static support"))
    }

    fn with_point_springs(
        &self,
        _springs: &[PointSpring],
        _time_step_s: f64,
    ) -> Result<Box<dyn Formulation>> {
        Err(self.not_built("a grounded point spring"))
    }

    fn point_spring_force(&self, _: &WingData, _: &RootPose, _: usize) -> Result<f64> {
        Err(self.not_built("a grounded point spring"))
    }
}
