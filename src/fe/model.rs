//! The immutable FE model of the wing (paper Eq. 12; docs §2.2): mesh, DOF numbering, the
//! assembled mass and stiffness, Rayleigh damping, and the output operators that read a
//! displacement vector (base moment, element-end moments, hinge angle).
//!
//! DOFs, in band order: node j carries (w_j, θ_j); the hinge node h carries (w_h, θ⁻, θ⁺),
//! θ⁻ the end rotation of beam 1 and θ⁺ the start rotation of beam 2. Node 0 is the clamp:
//! its two DOFs stay in the vectors (always zero) so that reactions can be read off the full
//! matrices; the solver works on the free DOFs `FIXED..`.

use super::band::SymBand;
use super::hinge::{HingeLaw, HingeState, WingCase};
use super::modal;
use super::params::{BeamSection, WingParams};
use crate::error::{Error, Result};

/// Number of clamped DOFs at the root (w0, θ0), numbered first.
pub const FIXED: usize = 2;
/// Index of the root rotation θ0: its row gives the clamp moment.
pub const ROOT_ROTATION: usize = 1;

/// One Hermite cubic beam element.
#[derive(Debug, Clone, Copy)]
pub struct Element {
    pub x0: f64,
    pub length: f64,
    pub ei: f64,
    pub rho_a: f64,
    /// Outer-fibre stress per unit bending moment, (d/2)/I (Eq. 11), at the element's two ends
    /// (they differ on a tapered beam).
    pub stress_per_moment: [f64; 2],
    /// Which beam: 0 proximal, 1 distal.
    pub beam: usize,
    /// Global DOFs (w_a, θ_a, w_b, θ_b).
    pub dofs: [usize; 4],
}

impl Element {
    /// Element stiffness EI/l³·[12 6l −12 6l; …] (Hermite cubic).
    pub fn stiffness(&self) -> [[f64; 4]; 4] {
        let l = self.length;
        let c = self.ei / l.powi(3);
        let m = [
            [12.0, 6.0 * l, -12.0, 6.0 * l],
            [6.0 * l, 4.0 * l * l, -6.0 * l, 2.0 * l * l],
            [-12.0, -6.0 * l, 12.0, -6.0 * l],
            [6.0 * l, 2.0 * l * l, -6.0 * l, 4.0 * l * l],
        ];
        m.map(|r| r.map(|v| c * v))
    }

    /// Consistent mass ρA·l/420·[156 22l 54 −13l; …].
    pub fn mass(&self) -> [[f64; 4]; 4] {
        let l = self.length;
        let c = self.rho_a * l / 420.0;
        let m = [
            [156.0, 22.0 * l, 54.0, -13.0 * l],
            [22.0 * l, 4.0 * l * l, 13.0 * l, -3.0 * l * l],
            [54.0, 13.0 * l, 156.0, -22.0 * l],
            [-13.0 * l, -3.0 * l * l, -22.0 * l, 4.0 * l * l],
        ];
        m.map(|r| r.map(|v| c * v))
    }

    /// Hermite shape functions at ξ ∈ [0, 1]: w(ξ) = N·(w_a, θ_a, w_b, θ_b).
    pub fn shape(&self, xi: f64) -> [f64; 4] {
        let l = self.length;
        let (x2, x3) = (xi * xi, xi * xi * xi);
        [
            1.0 - 3.0 * x2 + 2.0 * x3,
            l * (xi - 2.0 * x2 + x3),
            3.0 * x2 - 2.0 * x3,
            l * (x3 - x2),
        ]
    }

    /// Slope shape functions dN/dx at ξ.
    pub fn shape_slope(&self, xi: f64) -> [f64; 4] {
        let l = self.length;
        let x2 = xi * xi;
        [
            (-6.0 * xi + 6.0 * x2) / l,
            1.0 - 4.0 * xi + 3.0 * x2,
            (6.0 * xi - 6.0 * x2) / l,
            3.0 * x2 - 2.0 * xi,
        ]
    }

    /// Bending moments EI·w'' at the element's two ends from its nodal values.
    #[inline]
    pub fn end_moments(&self, u: [f64; 4]) -> (f64, f64) {
        let l = self.length;
        let c = self.ei / (l * l);
        let dw = u[2] - u[0];
        let a = c * (6.0 * dw - 4.0 * l * u[1] - 2.0 * l * u[3]);
        let b = c * (-6.0 * dw + 2.0 * l * u[1] + 4.0 * l * u[3]);
        (a, b)
    }
}

/// Rayleigh damping C = a·M + b·K_C (docs §2.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rayleigh {
    pub mass_coeff: f64,
    pub stiffness_coeff: f64,
}

impl Rayleigh {
    /// a, b giving damping ratio ζ at ω1 and ω2: a = 2ζω1ω2/(ω1+ω2), b = 2ζ/(ω1+ω2).
    pub fn from_two_modes(zeta: f64, omega1: f64, omega2: f64) -> Self {
        Rayleigh {
            mass_coeff: 2.0 * zeta * omega1 * omega2 / (omega1 + omega2),
            stiffness_coeff: 2.0 * zeta / (omega1 + omega2),
        }
    }
    /// Modal damping ratio ζ(ω) = a/(2ω) + bω/2.
    pub fn ratio_at(&self, omega: f64) -> f64 {
        self.mass_coeff / (2.0 * omega) + self.stiffness_coeff * omega / 2.0
    }
    pub const NONE: Rayleigh = Rayleigh {
        mass_coeff: 0.0,
        stiffness_coeff: 0.0,
    };
}

/// How damping is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DampingSpec {
    /// ζ on the first two modes of the unbuckled configuration (paper: ζ = 0.10).
    ModalRatio {
        zeta: f64,
        recompute_on_buckle: bool,
    },
    /// Given coefficients.
    Coefficients(Rayleigh),
}

impl DampingSpec {
    /// The wing file's ratio on the first two modes of the unbuckled wing, C fixed on buckling.
    pub fn of_wing(w: &WingParams) -> Self {
        DampingSpec::ModalRatio {
            zeta: w.damping_ratio,
            recompute_on_buckle: false,
        }
    }
}

impl Default for DampingSpec {
    fn default() -> Self {
        DampingSpec::ModalRatio {
            zeta: 0.10,
            recompute_on_buckle: false,
        }
    }
}

/// The hinge DOFs θ⁻ and θ⁺.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HingeDofs {
    pub node: usize,
    pub theta_minus: usize,
    pub theta_plus: usize,
}

/// Immutable FE model of one wing case.
#[derive(Debug, Clone)]
pub struct WingModel {
    pub params: WingParams,
    pub case: WingCase,
    pub law: HingeLaw,
    pub nodes_x: Vec<f64>,
    pub elements: Vec<Element>,
    pub hinge: Option<HingeDofs>,
    /// Full mass matrix (clamped DOFs included).
    pub mass: SymBand,
    /// Full stiffness of the beams alone (no hinge spring).
    pub beam_stiffness: SymBand,
    /// Damping of each hinge state: [intact, buckled]. Equal unless recomputed on buckling.
    pub damping: [Rayleigh; 2],
    /// The stiffness inside C = a·M + b·K_C, per hinge state (K of the unbuckled configuration
    /// by default, hinge spring included).
    pub damping_stiffness: [SymBand; 2],
    /// DOF index of the tip deflection.
    pub tip_w: usize,
}

/// The nodes along the span (each beam meshed uniformly; one element over the whole wing only
/// for a homogeneous wing of one section) and each element's beam.
fn mesh_nodes(params: &WingParams, hinged: bool) -> Result<(Vec<f64>, Vec<usize>)> {
    let (n1, n2) = params.element_split();
    let same_section = params.is_uniform()
        && params.beam1.diameter_m == params.beam2.diameter_m
        && params.beam1.youngs_modulus_pa == params.beam2.youngs_modulus_pa
        && params.beam1.density_kg_m3 == params.beam2.density_kg_m3;
    // mesh: nodes of each beam uniform; one element over the whole wing only for a
    // homogeneous wing of one section
    let mut nodes_x = vec![0.0];
    let mut beam_of = vec![];
    if n2 == 0 {
        if hinged || !same_section {
            return Err(Error::invalid(&params.name, "elements", "a wing with a costal break or two sections needs at least 2 elements (one per beam)"));
        }
        nodes_x.push(params.total_length_m());
        beam_of.push(0);
    } else {
        let (l1, l2) = (params.beam1.length_m, params.beam2.length_m);
        for j in 1..=n1 {
            nodes_x.push(l1 * j as f64 / n1 as f64);
            beam_of.push(0);
        }
        for j in 1..=n2 {
            nodes_x.push(l1 + l2 * j as f64 / n2 as f64);
            beam_of.push(1);
        }
    }
    Ok((nodes_x, beam_of))
}

impl WingModel {
    /// Builds the model with the wing's damping ratio (the paper's ζ = 10 %) on modes 1–2 of
    /// the unbuckled wing.
    pub fn new(params: &WingParams, case: WingCase) -> Result<Self> {
        Self::with_damping(params, case, DampingSpec::of_wing(params))
    }

    pub fn with_damping(params: &WingParams, case: WingCase, damping: DampingSpec) -> Result<Self> {
        params.validate(&params.name)?;
        let n1 = params.element_split().0;
        let hinged = case.has_hinge();
        let (nodes_x, beam_of) = mesh_nodes(params, hinged)?;
        let n_el = nodes_x.len() - 1;
        let hinge_node = if hinged { Some(n1) } else { None };
        // DOF numbering
        let w_dof = |j: usize| match hinge_node {
            Some(h) if j > h => 2 * j + 1,
            _ => 2 * j,
        };
        let theta_end = |j: usize| w_dof(j) + 1; // rotation seen by the element ending at j (θ⁻ at the hinge)
        let theta_start = |j: usize| match hinge_node {
            Some(h) if j == h => w_dof(j) + 2,
            _ => w_dof(j) + 1,
        };
        let n_all = 2 * (n_el + 1) + hinged as usize;
        let elements: Vec<Element> = (0..n_el)
            .map(|e| {
                let sec: &BeamSection = params.beam(beam_of[e]);
                // a tapered beam is meshed as a stepped one: properties at the element's middle
                let start = if beam_of[e] == 0 {
                    0.0
                } else {
                    params.beam1.length_m
                };
                let (sa, sb) = (nodes_x[e] - start, nodes_x[e + 1] - start);
                Element {
                    x0: nodes_x[e],
                    length: nodes_x[e + 1] - nodes_x[e],
                    ei: sec.ei_at(0.5 * (sa + sb)),
                    rho_a: sec.rho_a_at(0.5 * (sa + sb)),
                    stress_per_moment: [sec.stress_per_moment_at(sa), sec.stress_per_moment_at(sb)],
                    beam: beam_of[e],
                    dofs: [w_dof(e), theta_start(e), w_dof(e + 1), theta_end(e + 1)],
                }
            })
            .collect();
        let mut mass = SymBand::zeros(n_all);
        let mut beam_stiffness = SymBand::zeros(n_all);
        for el in &elements {
            let (ke, me) = (el.stiffness(), el.mass());
            for a in 0..4 {
                for b in 0..=a {
                    let (i, j) = (el.dofs[a], el.dofs[b]);
                    beam_stiffness.add(i, j, ke[a][b]);
                    mass.add(i, j, me[a][b]);
                }
            }
        }
        let hinge = hinge_node.map(|h| HingeDofs {
            node: h,
            theta_minus: theta_end(h),
            theta_plus: theta_start(h),
        });
        let law = HingeLaw::of(params, case);
        let mut model = WingModel {
            params: params.clone(),
            case,
            law,
            nodes_x,
            elements,
            hinge,
            mass,
            beam_stiffness,
            damping: [Rayleigh::NONE; 2],
            damping_stiffness: [SymBand::zeros(0), SymBand::zeros(0)],
            tip_w: w_dof(n_el),
        };
        let (d_intact, d_buckled, kc_buckled, k_intact) = model.rayleigh(damping)?;
        model.damping = [d_intact, d_buckled];
        model.damping_stiffness = [k_intact, kc_buckled];
        Ok(model)
    }

    /// The Rayleigh coefficients of the intact and buckled states and the stiffness in each
    /// state's stiffness-proportional damping (the intact K unless the buckled one is asked
    /// for); also K of the intact state.
    fn rayleigh(&self, damping: DampingSpec) -> Result<(Rayleigh, Rayleigh, SymBand, SymBand)> {
        let model = self;
        let hinged = self.hinge.is_some();
        let k_intact = model.stiffness(HingeState::Intact);
        let k_buckled = model.stiffness(HingeState::Buckled { positive: true });
        let (d_intact, d_buckled, kc_buckled) = match damping {
            DampingSpec::Coefficients(r) => (r, r, k_intact.clone()),
            DampingSpec::ModalRatio {
                zeta,
                recompute_on_buckle,
            } => {
                let r_of = |k: &SymBand| -> Result<Rayleigh> {
                    let lam = modal::lowest_eigenvalues(
                        &k.trailing(FIXED),
                        &model.mass.trailing(FIXED),
                        2,
                    )?;
                    Ok(Rayleigh::from_two_modes(zeta, lam[0].sqrt(), lam[1].sqrt()))
                };
                let ri = r_of(&k_intact)?;
                if recompute_on_buckle && hinged {
                    (ri, r_of(&k_buckled)?, k_buckled.clone())
                } else {
                    (ri, ri, k_intact.clone())
                }
            }
        };
        Ok((d_intact, d_buckled, kc_buckled, k_intact))
    }

    /// Number of DOFs including the two clamped ones.
    pub fn n_dofs(&self) -> usize {
        self.mass.order()
    }

    pub fn n_free(&self) -> usize {
        self.n_dofs() - FIXED
    }

    /// Full stiffness in a hinge state: beams + spring k(θ⁻ − θ⁺)² / 2.
    pub fn stiffness(&self, s: HingeState) -> SymBand {
        let mut k = self.beam_stiffness.clone();
        if let Some(h) = self.hinge {
            let ks = self.law.stiffness(s);
            k.add(h.theta_minus, h.theta_minus, ks);
            k.add(h.theta_plus, h.theta_plus, ks);
            k.add(h.theta_minus, h.theta_plus, -ks);
        }
        k
    }

    /// Index 0 intact, 1 buckled (for per-state arrays).
    #[inline]
    pub fn state_index(s: HingeState) -> usize {
        s.is_buckled() as usize
    }

    /// Hinge angle θ = θ⁻ − θ⁺ = W1'(L1) − W2'(0) (Eq. 9); 0 without a hinge.
    #[inline]
    pub fn hinge_angle(&self, q: &[f64]) -> f64 {
        match self.hinge {
            Some(h) => q[h.theta_minus] - q[h.theta_plus],
            None => 0.0,
        }
    }

    /// Base reaction moment M_base = E1I1·w''(0⁺), from the first element (docs §2.6).
    #[inline]
    pub fn base_moment(&self, q: &[f64]) -> f64 {
        let e = &self.elements[0];
        e.end_moments(self.element_values(0, q)).0
    }

    #[inline]
    pub fn element_values(&self, e: usize, q: &[f64]) -> [f64; 4] {
        self.elements[e].dofs.map(|d| q[d])
    }

    /// Tip deflection w(L).
    #[inline]
    pub fn tip_deflection(&self, q: &[f64]) -> f64 {
        q[self.tip_w]
    }

    /// Bending moment EI·w'' at both ends of every element: out[2e], out[2e+1].
    pub fn element_end_moments(&self, q: &[f64], out: &mut [f64]) {
        for (e, el) in self.elements.iter().enumerate() {
            let (a, b) = el.end_moments(el.dofs.map(|d| q[d]));
            out[2 * e] = a;
            out[2 * e + 1] = b;
        }
    }

    /// Largest outer-fibre |σ| over all element ends: (|σ|, x of that end).
    #[inline]
    pub fn peak_stress(&self, q: &[f64]) -> (f64, f64) {
        let mut best = (0.0f64, 0.0f64);
        for el in &self.elements {
            let (a, b) = el.end_moments(el.dofs.map(|d| q[d]));
            let sa = (a * el.stress_per_moment[0]).abs();
            let sb = (b * el.stress_per_moment[1]).abs();
            if sa > best.0 {
                best = (sa, el.x0);
            }
            if sb > best.0 {
                best = (sb, el.x0 + el.length);
            }
        }
        best
    }

    /// The rigid rotation about the root, r: w = x, θ = 1 (both hinge rotations), with K·r = 0.
    pub fn rigid_rotation(&self) -> Vec<f64> {
        let mut r = vec![0.0; self.n_dofs()];
        for el in &self.elements {
            r[el.dofs[0]] = el.x0;
            r[el.dofs[1]] = 1.0;
            r[el.dofs[2]] = el.x0 + el.length;
            r[el.dofs[3]] = 1.0;
        }
        r
    }

    /// Element containing x and the local coordinate ξ.
    pub fn locate(&self, x: f64) -> Option<(usize, f64)> {
        let l = self.params.total_length_m();
        if !(x.is_finite() && (0.0..=l * (1.0 + 1e-12)).contains(&x)) {
            return None;
        }
        let e = match self.nodes_x.binary_search_by(|p| p.total_cmp(&x)) {
            Ok(j) => j.saturating_sub(1).min(self.elements.len() - 1),
            Err(j) => (j - 1).min(self.elements.len() - 1),
        };
        let el = &self.elements[e];
        Some((e, ((x - el.x0) / el.length).clamp(0.0, 1.0)))
    }

    /// Adds the consistent nodal load of a transverse point force `force_n` at `x_m` to f.
    pub fn add_point_force(&self, f: &mut [f64], x_m: f64, force_n: f64) -> Result<()> {
        let (e, xi) = self.locate(x_m).ok_or_else(|| {
            Error::invalid(
                "point load",
                "x_m",
                format!("x = {x_m} m lies outside the wing"),
            )
        })?;
        let el = &self.elements[e];
        for (d, n) in el.dofs.iter().zip(el.shape(xi)) {
            f[*d] += force_n * n;
        }
        Ok(())
    }

    /// Adds the consistent nodal load of a point moment at `x_m` (work-conjugate to w').
    pub fn add_point_moment(&self, f: &mut [f64], x_m: f64, moment_nm: f64) -> Result<()> {
        let (e, xi) = self.locate(x_m).ok_or_else(|| {
            Error::invalid(
                "point moment",
                "x_m",
                format!("x = {x_m} m lies outside the wing"),
            )
        })?;
        let el = &self.elements[e];
        for (d, n) in el.dofs.iter().zip(el.shape_slope(xi)) {
            f[*d] += moment_nm * n;
        }
        Ok(())
    }

    /// Adds the consistent load of a transverse distributed force q(x) [N/m]
    /// (4-point Gauss per element: exact for q of degree ≤ 4).
    pub fn add_distributed_force(&self, f: &mut [f64], q: impl Fn(f64) -> f64) {
        const G: [(f64, f64); 4] = [
            (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
            (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
            (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
            (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
        ];
        for el in &self.elements {
            for (xi, w) in G {
                let load = q(el.x0 + xi * el.length) * w * el.length;
                for (d, n) in el.dofs.iter().zip(el.shape(xi)) {
                    f[*d] += load * n;
                }
            }
        }
    }

    /// Static equilibrium K(s) q = f (clamped DOFs zero).
    pub fn static_solve(&self, s: HingeState, f: &[f64]) -> Result<Vec<f64>> {
        let fact =
            super::band::BandLdlt::factor(&self.stiffness(s).trailing(FIXED)).map_err(|p| {
                Error::Singular {
                    what: "the stiffness (free block)".into(),
                    row: Some(p.row),
                }
            })?;
        let mut q = vec![0.0; self.n_dofs()];
        q[FIXED..].copy_from_slice(&f[FIXED..]);
        fact.solve_in_place(&mut q[FIXED..]);
        Ok(q)
    }

    /// Natural frequencies [Hz] of a hinge state: the lowest `count` of K φ = ω² M φ.
    pub fn natural_frequencies_hz(&self, s: HingeState, count: usize) -> Result<Vec<f64>> {
        let lam = modal::lowest_eigenvalues(
            &self.stiffness(s).trailing(FIXED),
            &self.mass.trailing(FIXED),
            count,
        )?;
        Ok(lam
            .iter()
            .map(|l| l.sqrt() / (2.0 * std::f64::consts::PI))
            .collect())
    }
}
