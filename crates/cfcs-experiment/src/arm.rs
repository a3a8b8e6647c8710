//! The arms of a study: the paper's FCS and CCS, and CCS without one of the SLGA's three
//! interactions (the ablation), each as the learner configuration it trains.

use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;

/// Which learner a run trains: the paper's two, and CCS without one of its three
/// interactions (the ablation study).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Arm {
    /// The plain fuzzy classifier system (SLGA off).
    Fcs,
    /// The proposed coevolutionary fuzzy classifier system.
    Ccs,
    /// CCS without extraction: the SLGA's fitness is its rules' strength sum, `N_m = 0`.
    CcsNoExtraction,
    /// CCS without regulation: an allele is dead once the rule it named is replaced.
    CcsNoRegulation,
    /// CCS without bias: the SLGA protects nothing (the classifier module runs as FCS's).
    CcsNoBias,
}

impl std::str::FromStr for Arm {
    type Err = String;

    /// `fcs`, `ccs`, `ccs-no-extraction`, `ccs-no-regulation` or `ccs-no-bias`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Arm::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| format!("{s:?} is not one of {}", Arm::NAMES.join(", ")))
    }
}

impl std::fmt::Display for Arm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Arm {
    /// Every arm: the paper's two, then the ablations in the paper's order of the
    /// interactions.
    pub const ALL: [Arm; 5] = [
        Arm::Fcs,
        Arm::Ccs,
        Arm::CcsNoExtraction,
        Arm::CcsNoRegulation,
        Arm::CcsNoBias,
    ];

    /// The names of [`Arm::ALL`], in its order (a parameter's choices).
    pub const NAMES: [&'static str; 5] = [
        "fcs",
        "ccs",
        "ccs-no-extraction",
        "ccs-no-regulation",
        "ccs-no-bias",
    ];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The learner configuration of this arm: identical but for the SLGA switch and, in the
    /// ablations, the interaction switched off.
    pub fn learner_config(self, cfg: &ExperimentConfig) -> cfcs::CfcsConfig {
        let mut c = cfg.learner.clone();
        c.slga.enabled = self != Arm::Fcs;
        match self {
            Arm::CcsNoExtraction => c.slga.extraction = false,
            Arm::CcsNoRegulation => c.slga.regulation = false,
            Arm::CcsNoBias => c.slga.bias = false,
            Arm::Fcs | Arm::Ccs => {}
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_arm_is_named_in_its_place_and_parsed_back() {
        for (i, a) in Arm::ALL.into_iter().enumerate() {
            assert_eq!(a as usize, i);
            assert_eq!(a.name().parse::<Arm>(), Ok(a));
            assert_eq!(a.to_string(), Arm::NAMES[i]);
        }
        assert!("slga".parse::<Arm>().is_err());
    }
}
