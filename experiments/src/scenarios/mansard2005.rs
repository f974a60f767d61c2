//! WIP
pub(crate) fn full_rank_scenario(_o: &super::RunOptions) -> anyhow::Result<crate::report::Report> { anyhow::bail!("wip") }
pub(crate) fn occlusion_scenario(_o: &super::RunOptions) -> anyhow::Result<crate::report::Report> { anyhow::bail!("wip") }
