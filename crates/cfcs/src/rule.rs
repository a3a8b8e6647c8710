//! A rule of the fuzzy classifier system: condition on the six front IR sensors and the
//! camera, action on the two wheels, strength, and the bookkeeping the GAs need.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::config::RuleBaseConfig;
use crate::fuzzy::IrGene;
use crate::perception::{Perception, IR_SENSORS};
use crate::pyramid::Pyramid;

/// The condition part: one gene per front IR sensor and the camera pyramid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// IR genes, sensors ds0..ds5 (left to right).
    pub ir: [IrGene; IR_SENSORS],
    /// Camera pyramid with colour vector.
    pub camera: Pyramid,
}

/// The action part: one triangular fuzzy number of fixed shape per wheel.
///
/// The triangles are symmetric, so their centroid, the defuzzified command, is the gene
/// itself: a normalised wheel speed in [-1, 1] (1 = forward at the robot's maximum speed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Action {
    /// Left wheel, in [-1, 1].
    pub left: f32,
    /// Right wheel, in [-1, 1].
    pub right: f32,
}

/// The kind of an action, for the paper's Figs. 8 and 9 ("the variety of action").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    /// Both wheels forward, nearly equal.
    Straight,
    /// Turning to the left (right wheel faster), forward or in place.
    Left,
    /// Turning to the right (left wheel faster), forward or in place.
    Right,
    /// Both wheels backward.
    Back,
}

impl ActionKind {
    /// All kinds, in plotting order.
    pub const ALL: [ActionKind; 4] = [
        ActionKind::Left,
        ActionKind::Straight,
        ActionKind::Right,
        ActionKind::Back,
    ];

    /// Position in [`ActionKind::ALL`].
    pub fn index(self) -> usize {
        match self {
            ActionKind::Left => 0,
            ActionKind::Straight => 1,
            ActionKind::Right => 2,
            ActionKind::Back => 3,
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            ActionKind::Straight => "straight",
            ActionKind::Left => "left",
            ActionKind::Right => "right",
            ActionKind::Back => "back",
        }
    }
}

impl Action {
    /// Classifies the action: backward if the mean speed is negative and the wheels nearly
    /// agree; straight if the wheels differ by less than a quarter of full speed; else a turn.
    pub fn kind(self) -> ActionKind {
        let diff = self.right - self.left;
        if diff.abs() < 0.25 {
            if self.left + self.right < 0.0 {
                ActionKind::Back
            } else {
                ActionKind::Straight
            }
        } else if diff > 0.0 {
            ActionKind::Left
        } else {
            ActionKind::Right
        }
    }

    /// A uniformly random action.
    pub fn random<R: Rng + ?Sized>(rng: &mut R) -> Self {
        Self {
            left: rng.random_range(-1.0..=1.0),
            right: rng.random_range(-1.0..=1.0),
        }
    }
}

/// Counters the GAs and the diagnostics need.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RuleStats {
    /// Unique id, never reused: tells profit sharing and the SLGA whether the rule at an index is
    /// still the one they saw.
    pub uid: u64,
    /// Decision step at which the rule was created.
    pub born_at: u64,
    /// Times the rule fired.
    pub activations: u64,
    /// Episodes in which the rule fired.
    pub episodes: u64,
}

/// One rule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rule {
    /// Condition part.
    pub condition: Condition,
    /// Action part.
    pub action: Action,
    /// Strength, reinforced by profit sharing; used by the GAs, and by action selection under
    /// [`Selection::Bid`](crate::config::Selection::Bid).
    pub strength: f64,
    /// Bookkeeping.
    pub stats: RuleStats,
}

fn random_ir_gene<R: Rng + ?Sized>(
    rng: &mut R,
    cfg: &RuleBaseConfig,
    around: Option<f32>,
) -> IrGene {
    if rng.random_bool(cfg.dont_care_prob) {
        IrGene::DontCare
    } else {
        match around {
            Some(x) => IrGene::At(x),
            // No draw when the probability is 0, so that the stream stays the literal preset's.
            None if cfg.ir_far_prob > 0.0 && rng.random_bool(cfg.ir_far_prob) => IrGene::At(0.0),
            None => IrGene::At(rng.random_range(0.0..=1.0)),
        }
    }
}

impl Rule {
    /// A rule with random genes: each IR gene don't care with `dont_care_prob`, else "nothing
    /// near" (0) with `ir_far_prob`, else uniform; the other genes uniform.
    pub fn random<R: Rng + ?Sized>(rng: &mut R, cfg: &RuleBaseConfig, uid: u64, step: u64) -> Self {
        let ir = std::array::from_fn(|_| random_ir_gene(rng, cfg, None));
        let camera = Pyramid {
            u: rng.random_range(0.0..=1.0),
            v: rng.random_range(0.0..=1.0),
            colour: std::array::from_fn(|_| rng.random_range(0.0..=1.0)),
        };
        Self::new(
            Condition { ir, camera },
            Action::random(rng),
            cfg.initial_strength,
            uid,
            step,
        )
    }

    /// A covering rule: its condition is centred on the perception (IR genes at the readings
    /// or don't care; the pyramid on a random pixel with that pixel's colour), its action
    /// `action`, or random when `None`.
    pub fn covering<R: Rng + ?Sized>(
        rng: &mut R,
        cfg: &RuleBaseConfig,
        p: &Perception,
        action: Option<Action>,
        strength: f64,
        uid: u64,
        step: u64,
    ) -> Self {
        let ir = std::array::from_fn(|i| random_ir_gene(rng, cfg, Some(p.ir()[i])));
        let img = p.image();
        let (x, y) = (
            rng.random_range(0..img.width()),
            rng.random_range(0..img.height()),
        );
        let camera = Pyramid {
            u: (x as f32 + 0.5) / img.width() as f32,
            v: (y as f32 + 0.5) / img.height() as f32,
            colour: img.pixel(x, y).map(|c| c as f32 / 255.0),
        };
        let action = action.unwrap_or_else(|| Action::random(rng));
        Self::new(Condition { ir, camera }, action, strength, uid, step)
    }

    /// A rule from its parts, with fresh statistics.
    pub fn new(condition: Condition, action: Action, strength: f64, uid: u64, step: u64) -> Self {
        Self {
            condition,
            action,
            strength,
            stats: RuleStats {
                uid,
                born_at: step,
                ..RuleStats::default()
            },
        }
    }

    /// Whether every gene is inside its domain and the strength is finite.
    pub fn is_valid(&self) -> bool {
        let unit = |x: f32| x.is_finite() && (0.0..=1.0).contains(&x);
        let c = &self.condition;
        c.ir.iter().all(|g| g.location().is_none_or(unit))
            && unit(c.camera.u)
            && unit(c.camera.v)
            && c.camera.colour.iter().all(|&x| unit(x))
            && [self.action.left, self.action.right]
                .iter()
                .all(|a| a.is_finite() && (-1.0..=1.0).contains(a))
            && self.strength.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn action_kinds() {
        let k = |l, r| Action { left: l, right: r }.kind();
        assert_eq!(k(1.0, 1.0), ActionKind::Straight);
        assert_eq!(k(0.2, 1.0), ActionKind::Left);
        assert_eq!(k(1.0, -1.0), ActionKind::Right);
        assert_eq!(k(-0.8, -0.7), ActionKind::Back);
    }

    #[test]
    fn random_rules_are_valid() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let cfg = RuleBaseConfig::default();
        for i in 0..200 {
            assert!(Rule::random(&mut rng, &cfg, i, 0).is_valid());
        }
    }
}
