//! Natural frequencies and mode shapes (paper §4.1, Fig. 7): homogeneous, intact-hinge and
//! buckled-hinge configurations, FE beside the exact characteristic-determinant values.

use crate::error::Result;
use crate::fe::model::FIXED;
use crate::fe::{exact, modal, HingeState, WingCase, WingModel, WingParams};
use serde::Serialize;

/// The three configurations of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Configuration {
    Homog,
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
    pub elements: usize,
    pub configurations: Vec<ConfigurationModes>,
}

/// The FE model of a configuration, undamped (modes need no damping).
fn undamped_model(wing: &WingParams, case: WingCase) -> Result<WingModel> {
    WingModel::with_damping(
        wing,
        case,
        crate::fe::DampingSpec::Coefficients(crate::fe::Rayleigh::NONE),
    )
}

/// FE frequencies of one configuration.
pub fn fe_frequencies_hz(wing: &WingParams, cfg: Configuration, count: usize) -> Result<Vec<f64>> {
    let (case, state) = cfg.case_and_state();
    undamped_model(wing, case)?.natural_frequencies_hz(state, count)
}

pub fn run_modal(wing: &WingParams, modes: usize) -> Result<ModalStudy> {
    let mut configurations = vec![];
    for cfg in Configuration::ALL {
        let (case, state) = cfg.case_and_state();
        let m = undamped_model(wing, case)?;
        let md = modal::lowest_modes(
            &m.stiffness(state).trailing(FIXED),
            &m.mass.trailing(FIXED),
            modes,
        )?;
        let w_dofs: Vec<usize> = (0..m.nodes_x.len())
            .map(|j| {
                if j == 0 {
                    usize::MAX
                } else {
                    m.elements[j - 1].dofs[2]
                }
            })
            .collect();
        let shapes = md
            .iter()
            .map(|mode| {
                let w: Vec<f64> = w_dofs
                    .iter()
                    .map(|&d| {
                        if d == usize::MAX {
                            0.0
                        } else {
                            mode.shape[d - FIXED]
                        }
                    })
                    .collect();
                let tip = *w.last().unwrap();
                w.iter().map(|v| v / tip).collect()
            })
            .collect();
        configurations.push(ConfigurationModes {
            name: cfg.name(),
            fe_hz: md.iter().map(|m| m.frequency_hz()).collect(),
            exact_hz: exact::natural_frequencies_hz(wing, case, state.is_buckled(), modes),
            x_nodes: m.nodes_x.clone(),
            shapes,
        });
    }
    Ok(ModalStudy {
        elements: wing.elements,
        configurations,
    })
}
