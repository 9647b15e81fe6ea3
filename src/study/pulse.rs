//! One half-sine pulse run (paper §4.2): the wing at rest, the tip pulse over [0, T_d] on a
//! grid of `steps` intervals, and the quantities of SPEC §6.

use crate::error::{count_within, within, Result};
use crate::fe::params::MAX_ELEMENTS;

/// Most steps of one pulse run (its series are kept in memory: about 0.1 kB per step).
pub const MAX_PULSE_STEPS: usize = 1_000_000;
use crate::fe::newmark::{HingeEvent, NewmarkScheme, SwitchMode};
use crate::fe::{
    DampingSpec, Deflection, HalfSinePulse, LoadDirection, WingCase, WingParams, WingSim,
    WingSimSpec,
};
use serde::Serialize;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct PulseSpec {
    pub case: WingCase,
    /// T_d as a fraction of T_wb.
    pub td_frac: f64,
    /// θc override [rad] (the sweep parameter); None keeps the wing's.
    pub theta_c_rad: Option<f64>,
    pub steps: usize,
    /// Element count override; None keeps the wing's.
    pub elements: Option<usize>,
    pub switch: SwitchMode,
    pub scheme: NewmarkScheme,
    /// Damping; None: the wing's ratio on modes 1–2 of the unbuckled wing.
    pub damping: Option<DampingSpec>,
    pub wingbeat_hz: f64,
    /// Beam theory (the paper's: small).
    pub deflection: Deflection,
    /// HHT-α of the large wing (0: average acceleration, as the small wing).
    pub hht_alpha: f64,
    /// Dead (the paper's) or follower tip load, for the large wing.
    pub direction: LoadDirection,
    /// Keep time series and the σ(x,t) map.
    pub record: bool,
}

impl PulseSpec {
    pub fn paper(case: WingCase, td_frac: f64) -> Self {
        PulseSpec {
            case,
            td_frac,
            theta_c_rad: None,
            steps: 500,
            elements: None,
            switch: SwitchMode::EndOfStep,
            scheme: NewmarkScheme::default(),
            damping: None,
            wingbeat_hz: crate::fe::loads::PAPER_WINGBEAT_HZ,
            deflection: Deflection::Small,
            hht_alpha: 0.0,
            direction: LoadDirection::Dead,
            record: false,
        }
    }

    /// The wing with this spec's overrides, validated (errors name the option: `pulse: field `<option>``).
    pub fn wing(&self, base: &WingParams) -> Result<WingParams> {
        // T_d from 1e-4 of the wingbeat (0.7 µs at 150 Hz) to a whole one
        within("pulse", "td_frac", self.td_frac, 1e-4, 1.0)?;
        count_within("pulse", "steps", self.steps, (1, MAX_PULSE_STEPS), None)?;
        within("pulse", "wingbeat_hz", self.wingbeat_hz, 1e-3, 1e4)?;
        let mut w = base.clone();
        if let Some(tc) = self.theta_c_rad {
            within("pulse", "theta_c_deg", tc.to_degrees(), 1e-6, 90.0)?;
            w.hinge.theta_c_rad = tc;
        }
        if let Some(n) = self.elements {
            count_within("pulse", "elements", n, (1, MAX_ELEMENTS), None)?;
            w.elements = n;
        }
        w.validate("pulse")?;
        Ok(w)
    }
}

/// Time series of one run (on the step grid; event points are not in here).
#[derive(Debug, Clone, Default, Serialize)]
pub struct PulseSeries {
    pub t: Vec<f64>,
    pub force: Vec<f64>,
    pub base_moment: Vec<f64>,
    pub clamp_moment: Vec<f64>,
    pub hinge_angle: Vec<f64>,
    pub hinge_buckled: Vec<u8>,
    pub tip_deflection: Vec<f64>,
    /// Node positions [m] of the stress map.
    pub x_nodes: Vec<f64>,
    /// σ at the nodes (mean of the adjacent element ends), one row per time.
    pub stress_map: RowMajor,
}

/// A table of numbers stored row after row in one buffer (serialised as a list of rows).
#[derive(Debug, Clone, Default)]
pub struct RowMajor {
    pub columns: usize,
    pub values: Vec<f64>,
}

impl RowMajor {
    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.columns..(i + 1) * self.columns]
    }
    pub fn rows(&self) -> usize {
        self.values.len().checked_div(self.columns).unwrap_or(0)
    }
}

impl Serialize for RowMajor {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.rows()))?;
        for i in 0..self.rows() {
            seq.serialize_element(self.row(i))?;
        }
        seq.end()
    }
}

/// The results of SPEC §6 for one pulse (SI; signed values keep their sign).
#[derive(Debug, Clone, Serialize)]
pub struct PulseResult {
    pub case: WingCase,
    pub deflection: Deflection,
    pub td_frac: f64,
    pub theta_c_deg: f64,
    pub steps: usize,
    pub elements: usize,
    pub f_max: f64,
    /// ΔL = ∫₀^{T_d} M_base dt.
    pub angular_impulse: f64,
    /// max |M_base|.
    pub peak_moment: f64,
    pub clamp_angular_impulse: f64,
    pub peak_clamp_moment: f64,
    pub peak_stress: f64,
    pub peak_stress_x: f64,
    pub peak_stress_t: f64,
    pub max_hinge_angle: f64,
    pub buckled_at_frac: Option<f64>,
    /// W − (T + U + D): energy balance residual relative to the work of the load.
    pub energy_error: f64,
    /// Discrete angular-momentum balance about the root, relative:
    /// (∫M_clamp − ΔH − a∫H + ∫rᵀF) / max(|∫M_clamp|, |ΔH|).
    pub momentum_balance_error: f64,
    pub work_of_load: f64,
    /// At t = T_d: kinetic energy, strain energy of the beams and of the spring, and the energy
    /// dissipated by damping and by buckling (W = T + U_beams + U_spring + D_damping + D_hinge).
    pub kinetic_energy: f64,
    pub strain_energy_beams: f64,
    pub strain_energy_spring: f64,
    pub damping_dissipation: f64,
    pub hinge_dissipation: f64,
    /// The hinge dashpot's part of `damping_dissipation`, and the snaps' (wing file `[hinge]`
    /// options; absent when off).
    #[serde(skip_serializing_if = "crate::fe::is_zero")]
    pub hinge_damping_dissipation: f64,
    #[serde(skip_serializing_if = "crate::fe::is_zero")]
    pub snap_dissipation: f64,
    /// What the snaps could not take (the wing's motion relative to the root held less).
    #[serde(skip_serializing_if = "crate::fe::is_zero")]
    pub snap_shortfall: f64,
    pub tip_deflection_end: f64,
    /// Tip shortening along the span at T_d (0 for the small wing).
    pub tip_shortening_end: f64,
    /// Newton iterations per step (1 for the small wing's single solve).
    pub newton_iterations_per_step: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub series: Option<PulseSeries>,
    #[serde(skip)]
    pub events: Vec<HingeEvent>,
}

/// Runs one pulse on `base` (the wing before the spec's overrides).
pub fn run_pulse(base: &WingParams, spec: &PulseSpec) -> Result<PulseResult> {
    let wing = spec.wing(base)?;
    let pulse = HalfSinePulse::paper(&wing, spec.td_frac, spec.wingbeat_hz);
    run_half_sine(&wing, spec, pulse)
}

/// Runs a given half-sine pulse (any amplitude, duration and position) on `wing` as it is;
/// `spec` gives the case, steps, switch mode, damping and formulation (its overrides are not
/// applied).
pub fn run_half_sine(
    wing: &WingParams,
    spec: &PulseSpec,
    pulse: HalfSinePulse,
) -> Result<PulseResult> {
    let h = pulse.duration_s / spec.steps as f64;
    let force = |t: f64| pulse.force(t);
    let mut sim = WingSim::new(
        wing,
        &WingSimSpec {
            deflection: spec.deflection,
            case: spec.case,
            damping: spec.damping.unwrap_or(DampingSpec::of_wing(wing)),
            time_step_s: h,
            switch: spec.switch,
            scheme: spec.scheme,
            hht_alpha: spec.hht_alpha,
            direction: spec.direction,
            track_energy: true,
        },
        pulse.x_m,
        &force,
    )?;
    let a_r = sim.mass_damping();
    let (x_nodes, stress_per_moment) = sim.mesh();
    let n_el = stress_per_moment.len();
    let mut series = spec.record.then(|| PulseSeries {
        x_nodes: x_nodes.clone(),
        ..Default::default()
    });
    let mut end_moments = vec![0.0; 2 * n_el];
    let mut record = |sim: &WingSim, series: &mut Option<PulseSeries>| {
        if let Some(s) = series {
            s.t.push(sim.t());
            s.force.push(pulse.force(sim.t()));
            s.base_moment.push(sim.base_moment());
            s.clamp_moment.push(sim.clamp_moment());
            s.hinge_angle.push(sim.hinge_angle());
            s.hinge_buckled.push(sim.hinge_state().code());
            s.tip_deflection.push(sim.tip_deflection());
            sim.element_end_moments(&mut end_moments);
            let nn = x_nodes.len();
            s.stress_map.columns = nn;
            s.stress_map.values.extend((0..nn).map(|j| {
                let left =
                    (j > 0).then(|| end_moments[2 * (j - 1) + 1] * stress_per_moment[j - 1][1]);
                let right = (j + 1 < nn).then(|| end_moments[2 * j] * stress_per_moment[j][0]);
                match (left, right) {
                    (Some(a), Some(b)) => 0.5 * (a + b),
                    (Some(a), None) | (None, Some(a)) => a,
                    (None, None) => 0.0,
                }
            }));
        }
    };
    record(&sim, &mut series);

    // running quantities, integrated by the trapezoidal rule over every node (grid and events)
    let mut acc = Accum::new(&sim);
    let mut events = vec![];
    for _ in 0..spec.steps {
        let step_events = sim.step(&force)?;
        for ev in &step_events {
            if ev.t < sim.t() {
                // an event strictly inside the step is a node of its own
                acc.node(
                    ev.t,
                    ev.base_moment,
                    ev.clamp_moment_before,
                    ev.angular_momentum,
                    ev.load_moment,
                    ev.hinge_angle,
                    ev.peak_stress,
                );
                // q̈ restarted: the next interval starts from the clamp moment after the switch
                acc.mc = ev.clamp_moment;
                acc.peak_clamp = acc.peak_clamp.max(ev.clamp_moment.abs());
            }
        }
        events.extend(step_events);
        acc.node(
            sim.t(),
            sim.base_moment(),
            sim.clamp_moment(),
            sim.angular_momentum(),
            sim.load_moment(),
            sim.hinge_angle(),
            sim.peak_stress(),
        );
        record(&sim, &mut series);
    }
    let h_end = sim.angular_momentum();
    let balance = acc.clamp_impulse - (h_end - acc.h0) - a_r * acc.int_h + acc.int_rf;
    let scale = acc.clamp_impulse.abs().max(h_end.abs()).max(1e-300);
    let en = sim.energies();
    let buckled_at = events
        .iter()
        .find(|e| e.to.is_buckled())
        .map(|e| e.t / pulse.duration_s);
    Ok(PulseResult {
        case: spec.case,
        deflection: spec.deflection,
        td_frac: spec.td_frac,
        theta_c_deg: wing.hinge.theta_c_rad.to_degrees(),
        steps: spec.steps,
        elements: n_el,
        f_max: pulse.f_max_n,
        angular_impulse: acc.impulse,
        peak_moment: acc.peak_moment,
        clamp_angular_impulse: acc.clamp_impulse,
        peak_clamp_moment: acc.peak_clamp,
        peak_stress: acc.peak_stress.0,
        peak_stress_x: acc.peak_stress.1,
        peak_stress_t: acc.peak_stress.2,
        max_hinge_angle: acc.max_theta,
        buckled_at_frac: buckled_at,
        energy_error: en.relative_residual(),
        momentum_balance_error: balance / scale,
        work_of_load: en.work_of_loads,
        kinetic_energy: en.kinetic,
        strain_energy_beams: en.strain_beams,
        strain_energy_spring: en.strain_spring,
        damping_dissipation: en.damping_dissipation,
        hinge_dissipation: en.hinge_dissipation,
        hinge_damping_dissipation: en.hinge_damping_dissipation,
        snap_dissipation: en.snap_dissipation,
        snap_shortfall: en.snap_shortfall,
        tip_deflection_end: sim.tip_deflection(),
        tip_shortening_end: sim.tip_shortening(),
        newton_iterations_per_step: sim.newton_iterations_per_step(),
        series,
        events,
    })
}

/// Trapezoidal integrals and peaks over the time nodes.
struct Accum {
    t: f64,
    m: f64,
    mc: f64,
    h: f64,
    rf: f64,
    h0: f64,
    impulse: f64,
    clamp_impulse: f64,
    int_h: f64,
    int_rf: f64,
    peak_moment: f64,
    peak_clamp: f64,
    peak_stress: (f64, f64, f64),
    max_theta: f64,
}

impl Accum {
    fn new(sim: &WingSim) -> Self {
        let mb = sim.base_moment();
        let mc = sim.clamp_moment();
        let ps = sim.peak_stress();
        let h = sim.angular_momentum();
        Accum {
            t: sim.t(),
            m: mb,
            mc,
            h,
            rf: sim.load_moment(),
            h0: h,
            impulse: 0.0,
            clamp_impulse: 0.0,
            int_h: 0.0,
            int_rf: 0.0,
            peak_moment: mb.abs(),
            peak_clamp: mc.abs(),
            peak_stress: (ps.0, ps.1, sim.t()),
            max_theta: sim.hinge_angle().abs(),
        }
    }

    /// Adds a time node (grid point or located event).
    #[allow(clippy::too_many_arguments)]
    fn node(&mut self, t: f64, m: f64, mc: f64, h: f64, rf: f64, theta: f64, ps: (f64, f64)) {
        let dt = t - self.t;
        self.impulse += 0.5 * dt * (self.m + m);
        self.clamp_impulse += 0.5 * dt * (self.mc + mc);
        self.int_h += 0.5 * dt * (self.h + h);
        self.int_rf += 0.5 * dt * (self.rf + rf);
        self.peak_moment = self.peak_moment.max(m.abs());
        self.peak_clamp = self.peak_clamp.max(mc.abs());
        if ps.0 > self.peak_stress.0 {
            self.peak_stress = (ps.0, ps.1, t);
        }
        self.max_theta = self.max_theta.max(theta.abs());
        self.t = t;
        self.m = m;
        self.mc = mc;
        self.h = h;
        self.rf = rf;
    }
}
