//! Natural frequencies and mode shapes (paper §4.1, Fig. 7): homogeneous, intact-hinge and
//! buckled-hinge configurations, FE beside the exact characteristic-determinant values.

use crate::error::Result;
use crate::fe::formulation::{self, Formulation};
use crate::fe::{exact, Deflection, FormulationSpec, HingeState, WingCase, WingParams};
use serde::Serialize;

/// The three configurations of the paper (`cb` names the intact one too).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Configuration {
    Homog,
    #[serde(alias = "cb")]
    Intact,
    Buckled,
}

impl Configuration {
    pub const ALL: [Configuration; 3] = [
        Configuration::Homog,
        Configuration::Intact,
        Configuration::Buckled,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Configuration::Homog => "homog",
            Configuration::Intact => "intact",
            Configuration::Buckled => "buckled",
        }
    }
    pub fn case_and_state(self) -> (WingCase, HingeState) {
        match self {
            Configuration::Homog => (WingCase::Homog, HingeState::Intact),
            Configuration::Intact => (WingCase::Cb, HingeState::Intact),
            Configuration::Buckled => (WingCase::Buckle, HingeState::Buckled { positive: true }),
        }
    }
    /// What the paper reports for f1 [Hz] (§4.1).
    pub fn paper_f1_hz(self) -> f64 {
        match self {
            Configuration::Homog => 517.0,
            Configuration::Intact => 798.0,
            Configuration::Buckled => 494.0,
        }
    }
}

/// One configuration's frequencies and mode shapes.
#[derive(Debug, Clone, Serialize)]
pub struct ConfigurationModes {
    pub name: &'static str,
    pub fe_hz: Vec<f64>,
    pub exact_hz: Vec<f64>,
    /// Node positions [m] and the transverse mode shapes there, tip normalised to +1.
    #[serde(skip)]
    pub x_nodes: Vec<f64>,
    #[serde(skip)]
    pub shapes: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ModalStudy {
    pub deflection: Deflection,
    pub elements: usize,
    pub configurations: Vec<ConfigurationModes>,
}

/// The formulation of a configuration, undamped (modes need no damping).
fn undamped(wing: &WingParams, case: WingCase, d: Deflection) -> Result<Box<dyn Formulation>> {
    formulation::build(d, wing, &FormulationSpec::undamped(case))
}

/// FE frequencies of one configuration: of the wing linearised about the undeformed state
/// (a theory with axial DOFs also lists its axial modes, far above the first bending modes).
pub fn fe_frequencies_hz(
    wing: &WingParams,
    cfg: Configuration,
    count: usize,
    deflection: Deflection,
) -> Result<Vec<f64>> {
    let (case, state) = cfg.case_and_state();
    undamped(wing, case, deflection)?.natural_frequencies_hz(state, count)
}

pub fn run_modal(wing: &WingParams, modes: usize, deflection: Deflection) -> Result<ModalStudy> {
    let mut configurations = vec![];
    for cfg in Configuration::ALL {
        let (case, state) = cfg.case_and_state();
        let f = undamped(wing, case, deflection)?;
        let md = f.linear_modes(state, modes)?;
        let shapes = md
            .iter()
            .map(|mode| {
                let w = &mode.transverse;
                let tip = w.last().copied().unwrap_or(1.0);
                w.iter().map(|v| v / tip).collect()
            })
            .collect();
        configurations.push(ConfigurationModes {
            name: cfg.name(),
            fe_hz: md.iter().map(|m| m.frequency_hz).collect(),
            exact_hz: exact::natural_frequencies_hz(wing, case, state.is_buckled(), modes),
            x_nodes: f.mesh().nodes_x.clone(),
            shapes,
        });
    }
    Ok(ModalStudy {
        deflection,
        elements: wing.elements,
        configurations,
    })
}
