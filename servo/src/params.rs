//! Scheme parameters: a static table of specs per law, values checked on set.

/// One parameter: name, unit, valid range, default, and for a choice the
/// names of its values (the value is then the index of the choice).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub help: &'static str,
    pub default: f64,
    pub min: f64,
    pub max: f64,
    /// Names of the values of a choice parameter (empty for a number).
    pub choices: &'static [&'static str],
}

impl ParamSpec {
    /// A real-valued parameter.
    pub const fn real(
        name: &'static str,
        unit: &'static str,
        help: &'static str,
        default: f64,
        min: f64,
        max: f64,
    ) -> Self {
        Self {
            name,
            unit,
            help,
            default,
            min,
            max,
            choices: &[],
        }
    }

    /// A choice among named values; `default` is an index into `choices`.
    pub const fn choice(
        name: &'static str,
        help: &'static str,
        default: usize,
        choices: &'static [&'static str],
    ) -> Self {
        Self {
            name,
            unit: "",
            help,
            default: default as f64,
            min: 0.0,
            max: (choices.len() - 1) as f64,
            choices,
        }
    }
}

/// Why a parameter could not be set; nothing changed. Carries no heap data
/// so that the loop can report it without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamError {
    /// No parameter of that name in this scheme.
    Unknown,
    NotFinite {
        value: f64,
    },
    OutOfRange {
        value: f64,
        spec: &'static ParamSpec,
    },
    /// Not one of the choice names.
    UnknownChoice {
        spec: &'static ParamSpec,
    },
}

impl ParamError {
    /// Writes the message for parameter `name` of a table (no allocation
    /// when `out` is a fixed buffer).
    pub fn describe(
        &self,
        name: &str,
        table: &ParamTable,
        out: &mut impl core::fmt::Write,
    ) -> core::fmt::Result {
        match self {
            Self::Unknown => {
                write!(out, "unknown parameter {name:?}; known:")?;
                for s in table.specs() {
                    write!(out, " {}", s.name)?;
                }
                Ok(())
            }
            Self::NotFinite { value } => write!(out, "{name} = {value} is not finite"),
            Self::OutOfRange { value, spec } if !spec.choices.is_empty() => write!(
                out,
                "{name} = {value} is not a choice index 0..={}",
                spec.choices.len() - 1
            ),
            Self::OutOfRange { value, spec } => write!(
                out,
                "{name} = {value} is outside [{}, {}] {}",
                spec.min, spec.max, spec.unit
            ),
            Self::UnknownChoice { spec } if spec.choices.is_empty() => write!(
                out,
                "{name} takes a number in [{}, {}] {}, not a name",
                spec.min, spec.max, spec.unit
            ),
            Self::UnknownChoice { spec } => {
                write!(out, "{name} has no such choice; choices:")?;
                for c in spec.choices {
                    write!(out, " {c}")?;
                }
                Ok(())
            }
        }
    }
}

/// Most parameters a law may have.
pub const MAX_PARAMS: usize = 32;

/// The parameter values of one law.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamTable {
    specs: &'static [ParamSpec],
    values: [f64; MAX_PARAMS],
}

impl ParamTable {
    /// A table holding every default.
    pub fn new(specs: &'static [ParamSpec]) -> Self {
        assert!(specs.len() <= MAX_PARAMS, "too many parameters");
        let mut values = [0.0; MAX_PARAMS];
        for (v, s) in values.iter_mut().zip(specs) {
            *v = s.default;
        }
        Self { specs, values }
    }

    pub fn specs(&self) -> &'static [ParamSpec] {
        self.specs
    }

    /// Value by index (the law's own constants index it).
    #[inline]
    pub fn get(&self, index: usize) -> f64 {
        self.values[index]
    }

    /// Value of a choice parameter, as its index.
    #[inline]
    pub fn choice(&self, index: usize) -> usize {
        self.values[index] as usize
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.specs.iter().position(|s| s.name == name)
    }

    pub fn value_of(&self, name: &str) -> Option<f64> {
        self.index_of(name).map(|i| self.values[i])
    }

    /// Sets a number, checking name, finiteness and range. Choice parameters
    /// take the index of a choice.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let i = self.index_of(name).ok_or(ParamError::Unknown)?;
        self.set_index(i, value)
    }

    /// Sets a number by index, with the same checks as `set`.
    pub fn set_index(&mut self, i: usize, value: f64) -> Result<(), ParamError> {
        let spec = self.specs.get(i).ok_or(ParamError::Unknown)?;
        if !value.is_finite() {
            return Err(ParamError::NotFinite { value });
        }
        let integral = spec.choices.is_empty() || value.fract() == 0.0;
        if value < spec.min || value > spec.max || !integral {
            return Err(ParamError::OutOfRange { value, spec });
        }
        self.values[i] = value;
        Ok(())
    }

    /// Sets a choice parameter by the name of its value.
    pub fn set_choice(&mut self, name: &str, choice: &str) -> Result<(), ParamError> {
        let i = self.index_of(name).ok_or(ParamError::Unknown)?;
        let spec = &self.specs[i];
        match spec.choices.iter().position(|c| *c == choice) {
            Some(k) => {
                self.values[i] = k as f64;
                Ok(())
            }
            None => Err(ParamError::UnknownChoice { spec }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_name_given_to_a_numeric_parameter_says_it_takes_a_number() {
        let mut t = ParamTable::new(SPECS);
        let e = t
            .set_choice("lambda", "fast")
            .expect_err("lambda is a number");
        let mut m = String::new();
        e.describe("classic.lambda", &t, &mut m).expect("text");
        assert_eq!(
            m, "classic.lambda takes a number in [0, 10] 1/s, not a name",
            "the message says what lambda accepts"
        );
    }

    const SPECS: &[ParamSpec] = &[
        ParamSpec::real("lambda", "1/s", "gain", 0.5, 0.0, 10.0),
        ParamSpec::choice(
            "interaction",
            "L source",
            0,
            &["current", "desired", "mean"],
        ),
    ];

    #[test]
    fn out_of_range_and_non_finite_values_change_nothing() {
        let mut t = ParamTable::new(SPECS);
        let err = t
            .set("lambda", 11.0)
            .expect_err("above max must be rejected");
        let mut msg = String::new();
        err.describe("classic.lambda", &t, &mut msg)
            .expect("formats");
        assert_eq!(msg, "classic.lambda = 11 is outside [0, 10] 1/s");
        assert!(t.set("lambda", f64::NAN).is_err(), "NaN must be rejected");
        assert!(
            t.set("gamma", 1.0).is_err(),
            "unknown name must be rejected"
        );
        assert_eq!(
            t.value_of("lambda"),
            Some(0.5),
            "a rejected set changes nothing"
        );
        t.set("lambda", 2.0).expect("in range");
        assert_eq!(t.get(0), 2.0);
    }

    #[test]
    fn choices_are_set_by_name_or_index() {
        let mut t = ParamTable::new(SPECS);
        t.set_choice("interaction", "mean").expect("known choice");
        assert_eq!(t.choice(1), 2);
        assert!(
            t.set("interaction", 1.5).is_err(),
            "a choice index must be whole"
        );
        assert!(
            t.set_choice("interaction", "median").is_err(),
            "unknown choice"
        );
    }
}
