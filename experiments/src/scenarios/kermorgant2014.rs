//! WIP
pub(crate) fn wall_scenario(_o: &super::RunOptions) -> anyhow::Result<crate::report::Report> { anyhow::bail!("wip") }
pub(crate) fn sweep_scenario(_o: &super::RunOptions) -> anyhow::Result<crate::report::Report> { anyhow::bail!("wip") }
