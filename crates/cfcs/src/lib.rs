//! # cfcs: the coevolutionary fuzzy classifier system
//!
//! A pure, deterministic implementation of Handa, Noda, Konishi, Baba and Katai (2001),
//! "Perception-action rule acquisition by coevolutionary fuzzy classifier system". No ROS, no
//! I/O beyond (de)serialising strings; all randomness from one seeded RNG the learner owns.
//!
//! ## Where each mechanism of the paper lives
//!
//! | paper | module |
//! |---|---|
//! | triangular fuzzy numbers, don't care (3.1) | [`fuzzy`] |
//! | pyramid fuzzy number with colour vector (3.1) | [`pyramid`] |
//! | rule, action on two wheels (2.2, 3.1) | [`rule`] |
//! | fuzzy rule base | [`rule_base`] |
//! | inference engine: matching, best-matching rule (2.2) | [`matching`] |
//! | profit sharing, Delta_i = A(i,E) sum r_t / \|E\| (2.2) | [`profit_sharing`] |
//! | genetic search of rules in the classifier module (Fig. 2) | [`rule_ga`] |
//! | Symbol-Level GA; extraction, regulation, bias (2.1, 2.3) | [`slga`] |
//! | the control loop (Fig. 2); FCS = SLGA switched off | [`learner`] |
//! | parameters (none published) | [`config`] |
//! | perception: six front IR readings and an RGB image | [`perception`] |
//! | per-decision explanation | [`explain`] |
//!
//! ## Use, one perception at a time
//!
//! ```
//! use cfcs::{CfcsConfig, Image, Learner, Perception};
//! let mut learner = Learner::from_seed(CfcsConfig::default(), 7).unwrap();
//! let p = Perception::new([0.0; 6], Image::black(80, 60)).unwrap();
//! let d = learner.decide(&p);          // fire the best-matching rule
//! assert!((-1.0..=1.0).contains(&d.action.left));
//! learner.reward(1.0);                 // reward for that step
//! let report = learner.end_episode();  // profit sharing
//! assert_eq!(report.steps, 1);
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod explain;
pub mod fuzzy;
pub mod learner;
pub mod matching;
pub mod perception;
pub mod profit_sharing;
pub mod pyramid;
pub mod rule;
pub mod rule_base;
pub mod rule_ga;
pub mod slga;

pub use config::{CfcsConfig, CreditFunction, NoMatchPolicy, TNorm};
pub use explain::Explanation;
pub use learner::{CfcsRng, Counters, Decision, Learner, StateError};
pub use matching::MatchDegree;
pub use perception::{Image, Perception, PerceptionError, IR_SENSORS};
pub use rule::{Action, ActionKind, Rule};
pub use rule_base::{RuleBase, RuleFile};
