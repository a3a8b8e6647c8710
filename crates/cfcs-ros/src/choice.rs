//! Named choices: the enums whose values are words (clock modes, sync modes, profiles, command
//! types), declared with `choices!` (crate-private), and the error of a word that is none of them.

use thiserror::Error;

/// A word that is not one of the accepted choices (clock modes, sync modes, profiles, command
/// types).
#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error("{value:?} is not {expected}")]
pub struct ParseError {
    /// What was given.
    pub value: String,
    /// The choices, as a phrase ("lock_step or real_time").
    pub expected: &'static str,
}

/// An enum of named choices (a parameter's words): the variants with their names,
/// `CHOICES` (the names, for the parameter's domain) and `FromStr` ([`ParseError`] naming them).
macro_rules! choices {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident { $( $(#[$vmeta:meta])* $variant:ident = $word:literal ),+ $(,)? }
        expected $expected:literal
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        $vis enum $name {
            $( $(#[$vmeta])* $variant ),+
        }

        impl $name {
            /// The accepted names.
            pub const CHOICES: &'static [&'static str] = &[$($word),+];
        }

        impl std::str::FromStr for $name {
            type Err = $crate::choice::ParseError;

            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $( $word => Ok(Self::$variant), )+
                    _ => Err($crate::choice::ParseError {
                        value: s.into(),
                        expected: $expected,
                    }),
                }
            }
        }
    };
}
pub(crate) use choices;
