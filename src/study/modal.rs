//! Natural frequencies and mode shapes (paper §4.1, Fig. 7): homogeneous, intact-hinge and
//! buckled-hinge configurations, FE beside the exact characteristic-determinant values.

use crate::error::Result;
use crate::fe::corot::{CorotModel, FIXED_LARGE};
use crate::fe::model::FIXED;
use crate::fe::{exact, modal, Deflection, HingeState, WingCase, WingModel, WingParams};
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
    pub deflection: Deflection,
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

/// FE frequencies of one configuration: of the Hermite wing, or of the co-rotational wing
/// linearised about the undeformed state (whose modes also include the axial ones, far above
/// the first bending modes).
pub fn fe_frequencies_hz(
    wing: &WingParams,
    cfg: Configuration,
    count: usize,
    deflection: Deflection,
) -> Result<Vec<f64>> {
    let (case, state) = cfg.case_and_state();
    match deflection {
        Deflection::Small => undamped_model(wing, case)?.natural_frequencies_hz(state, count),
        Deflection::Large => CorotModel::with_damping(
            wing,
            case,
            crate::fe::DampingSpec::Coefficients(crate::fe::Rayleigh::NONE),
        )?
        .natural_frequencies_hz(state, count),
    }
}

pub fn run_modal(wing: &WingParams, modes: usize, deflection: Deflection) -> Result<ModalStudy> {
    let mut configurations = vec![];
    for cfg in Configuration::ALL {
        let (case, state) = cfg.case_and_state();
        let m = undamped_model(wing, case)?;
        // the transverse DOF of each node, in the free block (None at the root)
        let (md, w_dofs): (_, Vec<Option<usize>>) = match deflection {
            Deflection::Small => (
                modal::lowest_modes(
                    &m.stiffness(state).trailing(FIXED),
                    &m.mass.trailing(FIXED),
                    modes,
                )?,
                (0..m.nodes_x.len())
                    .map(|j| (j > 0).then(|| m.elements[j - 1].dofs[2] - FIXED))
                    .collect(),
            ),
            Deflection::Large => {
                let c = CorotModel::with_damping(
                    wing,
                    case,
                    crate::fe::DampingSpec::Coefficients(crate::fe::Rayleigh::NONE),
                )?;
                let (k, mm) = c.linearized(state);
                (
                    modal::lowest_modes(&k, &mm, modes)?,
                    (0..c.nodes_x.len())
                        .map(|j| (j > 0).then(|| c.node_uw[j][1] - FIXED_LARGE))
                        .collect(),
                )
            }
        };
        let shapes = md
            .iter()
            .map(|mode| {
                let w: Vec<f64> = w_dofs
                    .iter()
                    .map(|d| d.map_or(0.0, |d| mode.shape[d]))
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
        deflection,
        elements: wing.elements,
        configurations,
    })
}
