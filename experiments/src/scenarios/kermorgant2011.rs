//! WIP
pub(crate) fn rotation_scenario(_o: &super::RunOptions) -> anyhow::Result<crate::report::Report> { anyhow::bail!("wip") }
pub(crate) fn sweep_scenario(_o: &super::RunOptions) -> anyhow::Result<crate::report::Report> { anyhow::bail!("wip") }
pub(crate) fn viper_scenario(_o: &super::RunOptions) -> anyhow::Result<crate::report::Report> { anyhow::bail!("wip") }
