//! Settings enums by name: each configuration enum's option names (`"fast"`, `"minmax"`) in
//! one place, read by `FromStr` and written by `name()`, so that the command line, the Python
//! module and error messages say the same words (RON files use the variants' own names,
//! through serde).

/// A setting's value that is not one of its names.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{value}` is not a {what}; use one of: {}", known.join(", "))]
pub struct UnknownOption {
    /// What the setting is ("solver").
    pub what: &'static str,
    /// The value given.
    pub value: String,
    /// The names it may take.
    pub known: &'static [&'static str],
}

/// Gives a settings enum its option names: `NAMES`, `name()` and `FromStr` (error
/// [`UnknownOption`]), from one table of `Variant => "name"`.
#[macro_export]
macro_rules! option_names {
    ($ty:ty, $what:literal, { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// The option names, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// This value's option name.
            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $name),+
                }
            }
        }

        impl std::str::FromStr for $ty {
            type Err = $crate::UnknownOption;

            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($name => Ok(Self::$variant),)+
                    _ => Err($crate::UnknownOption {
                        what: $what,
                        value: s.to_string(),
                        known: Self::NAMES,
                    }),
                }
            }
        }
    };
}

option_names!(crate::SolverKind, "solver", { Fast => "fast", Clarabel => "clarabel" });
option_names!(crate::Criterion, "criterion", {
    Quadratic => "quadratic",
    Cubic => "cubic",
    MinMax => "minmax",
});
option_names!(crate::StrainMode, "strain mode", { Kinematic => "kinematic", Free => "free" });

#[cfg(test)]
mod tests {
    use crate::{Criterion, SolverKind, StrainMode};

    #[test]
    fn every_name_reads_back_as_its_value_and_an_unknown_one_lists_them() {
        for name in Criterion::NAMES {
            assert_eq!(name.parse::<Criterion>().unwrap().name(), *name);
        }
        for name in SolverKind::NAMES {
            assert_eq!(name.parse::<SolverKind>().unwrap().name(), *name);
        }
        for name in StrainMode::NAMES {
            assert_eq!(name.parse::<StrainMode>().unwrap().name(), *name);
        }
        let err = "min-max".parse::<Criterion>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "`min-max` is not a criterion; use one of: quadratic, cubic, minmax"
        );
    }
}
