//! Every scheme, built once at start-up with its workspace, so that a switch
//! at run time is a choice of index and allocates nothing.

use super::{classic, directional, fusion, gpm, hold, weighted, ControlLaw, Dims};

/// The schemes the daemon knows, in the order `servoctl` lists them.
pub struct Registry {
    laws: Vec<Box<dyn ControlLaw>>,
}

impl Registry {
    /// Builds every law for the given sizes.
    pub fn new(dims: Dims) -> Self {
        let laws: Vec<Box<dyn ControlLaw>> = vec![
            Box::new(hold::HoldLaw::new()),
            Box::new(classic::ClassicLaw::new(dims)),
            Box::new(gpm::GpmLaw::new(dims)),
            Box::new(directional::DirectionalLaw::new(dims)),
            Box::new(fusion::FusionLaw::new(dims)),
            Box::new(weighted::WeightedLaw::new(dims)),
        ];
        Self { laws }
    }

    /// Names of the schemes, comma-separated, for error messages.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.laws.iter().map(|l| l.name())
    }

    pub fn names_joined(&self) -> String {
        self.names().collect::<Vec<_>>().join(", ")
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.laws.iter().position(|l| l.name() == name)
    }

    pub fn len(&self) -> usize {
        self.laws.len()
    }

    pub fn is_empty(&self) -> bool {
        self.laws.is_empty()
    }

    pub fn get(&self, i: usize) -> &dyn ControlLaw {
        self.laws[i].as_ref()
    }

    pub fn get_mut(&mut self, i: usize) -> &mut dyn ControlLaw {
        self.laws[i].as_mut()
    }

    /// Two distinct laws at once (the blend computes both in one tick).
    pub fn pair_mut(&mut self, a: usize, b: usize) -> (&mut dyn ControlLaw, &mut dyn ControlLaw) {
        assert!(a != b, "pair_mut needs two distinct laws");
        if a < b {
            let (lo, hi) = self.laws.split_at_mut(b);
            (lo[a].as_mut(), hi[0].as_mut())
        } else {
            let (lo, hi) = self.laws.split_at_mut(a);
            (hi[0].as_mut(), lo[b].as_mut())
        }
    }
}
