//! Relations between the parameters of one scheme that their ranges alone
//! cannot state (ρ_a below ρ, e_0 below e_1, λ(∞) not above λ(0)). Checked
//! at configuration load (`[schemes.*]`) and on every `servoctl set`, after
//! the value is in range: a violation names both keys and changes nothing.
//! No allocation: the controller formats the message into its fixed text.

use servo::ParamTable;

/// `lesser` must be below `greater` (or equal, when `equal_ok`), in
/// scheme `scheme`, while the choice `when` (parameter, value) holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Relation {
    pub scheme: &'static str,
    pub lesser: &'static str,
    pub greater: &'static str,
    pub equal_ok: bool,
    pub when: Option<(&'static str, &'static str)>,
    /// Why, for the message.
    pub why: &'static str,
}

const fn below(
    scheme: &'static str,
    lesser: &'static str,
    greater: &'static str,
    why: &'static str,
) -> Relation {
    Relation {
        scheme,
        lesser,
        greater,
        equal_ok: false,
        when: None,
        why,
    }
}

/// Every relation, by scheme.
pub const RELATIONS: &[Relation] = &[
    below(
        "fusion",
        "e_0",
        "e_1",
        "ξ rises from 0 at e_0 to 1 at e_1 (eq. 27)",
    ),
    below(
        "fusion",
        "rho_a",
        "rho",
        "the activation margin lies inside the safe margin (eq. 11)",
    ),
    below(
        "weighted",
        "e_0",
        "e_1",
        "ξ rises from 0 at e_0 to 1 at e_1 (eq. 49)",
    ),
    below(
        "weighted",
        "rho_a_joint",
        "rho_joint",
        "the activation margin lies inside the safe margin (eq. 41)",
    ),
    below(
        "weighted",
        "rho_a_eye_in_hand",
        "rho_eye_in_hand",
        "the activation margin lies inside the safe margin (eq. 41)",
    ),
    below(
        "weighted",
        "rho_a_eye_to_hand",
        "rho_eye_to_hand",
        "the activation margin lies inside the safe margin (eq. 41)",
    ),
    Relation {
        scheme: "weighted",
        lesser: "lambda_inf",
        greater: "lambda",
        equal_ok: true,
        when: Some(("gain", "adaptive")),
        why: "the adaptive gain of eq. (50) falls from λ(0) = lambda to λ(∞) = lambda_inf",
    },
];

/// A relation that does not hold, with the two values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    pub relation: &'static Relation,
    pub lesser: f64,
    pub greater: f64,
}

impl Violation {
    /// "`prefix`e_0 = 0.5 must be below `prefix`e_1 = 0.3: why", where
    /// `prefix` is how the keys are spelled (`schemes.fusion.`, `fusion.`).
    pub fn describe(&self, prefix: &str, out: &mut impl core::fmt::Write) -> core::fmt::Result {
        let r = self.relation;
        let cmp = if r.equal_ok {
            "must not exceed"
        } else {
            "must be below"
        };
        write!(
            out,
            "{prefix}{} = {} {cmp} {prefix}{} = {}",
            r.lesser, self.lesser, r.greater, self.greater
        )?;
        if let Some((choice, value)) = r.when {
            write!(out, " when {prefix}{choice} = {value}")?;
        }
        write!(out, ": {}", r.why)
    }
}

/// The first relation of `scheme` that `table` breaks.
pub fn check(scheme: &str, table: &ParamTable) -> Result<(), Violation> {
    for r in RELATIONS.iter().filter(|r| r.scheme == scheme) {
        if let Some((choice, value)) = r.when {
            let Some(i) = table.index_of(choice) else {
                continue;
            };
            let chosen = table.specs()[i].choices.get(table.choice(i));
            if chosen != Some(&value) {
                continue;
            }
        }
        let (Some(a), Some(b)) = (table.value_of(r.lesser), table.value_of(r.greater)) else {
            continue;
        };
        let holds = if r.equal_ok { a <= b } else { a < b };
        if !holds {
            return Err(Violation {
                relation: r,
                lesser: a,
                greater: b,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo::registry::Registry;

    fn registry() -> Registry {
        Registry::new(servo::task::TASK_DIMS)
    }

    #[test]
    fn every_relation_names_parameters_its_scheme_has_and_the_defaults_keep_them() {
        let reg = registry();
        for r in RELATIONS {
            let i = reg.index_of(r.scheme).expect("a known scheme");
            let p = reg.get(i).params();
            for name in [r.lesser, r.greater].into_iter().chain(r.when.map(|w| w.0)) {
                assert!(p.index_of(name).is_some(), "{}.{name} exists", r.scheme);
            }
            assert_eq!(check(r.scheme, p), Ok(()), "{}: defaults hold", r.scheme);
        }
    }

    #[test]
    fn a_broken_relation_is_named_with_both_keys_and_values() {
        let mut reg = registry();
        let i = reg.index_of("fusion").expect("fusion");
        let p = reg.get_mut(i).params_mut();
        p.set("e_1", 0.3).expect("in range");
        p.set("e_0", 0.5).expect("in range");
        let v = check("fusion", p).expect_err("e_0 > e_1");
        let mut m = String::new();
        v.describe("fusion.", &mut m).expect("text");
        assert!(
            m.starts_with("fusion.e_0 = 0.5 must be below fusion.e_1 = 0.3"),
            "both keys and values: {m}"
        );
    }

    #[test]
    fn the_adaptive_gain_relation_holds_only_while_the_gain_is_adaptive() {
        let mut reg = registry();
        let i = reg.index_of("weighted").expect("weighted");
        let p = reg.get_mut(i).params_mut();
        p.set("lambda", 0.5).expect("in range");
        p.set("lambda_inf", 2.0).expect("in range");
        p.set_choice("gain", "constant").expect("a choice");
        assert_eq!(
            check("weighted", p),
            Ok(()),
            "λ∞ is unused by a constant gain"
        );
        p.set_choice("gain", "adaptive").expect("a choice");
        let v = check("weighted", p).expect_err("λ(∞) > λ(0)");
        assert_eq!(v.relation.lesser, "lambda_inf", "names λ∞");
    }
}
