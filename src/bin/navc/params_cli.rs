//! `--params FILE`, `-p NAME:=VALUE` and `--node-name` of `navc replay` and `navc simulate`: the
//! node's own parameters, read and checked by the code the node uses (`nav_correction::params`).

use nav_correction::params::file::node_fqn;
use nav_correction::params::offline::Params;
use nav_correction::params::settings::{NodeSettings, SimSettings};

#[derive(clap::Args, Debug, Clone, Default)]
pub struct ParamArgs {
    /// Parameter file, repeatable, read in order as the node's `--params-file`: the node's own
    /// (e.g. config/nav_correction_node.yaml: `/**:` or node-name sections with
    /// `ros__parameters:`; every key checked as the node checks it), or, with no
    /// `ros__parameters` anywhere, the shorthand: the pipeline's keys (`PipelineConfig`, the
    /// node's `filter.*`) at the top level for replay, platform_sim's keys for simulate.
    #[arg(long = "params", visible_alias = "params-file", value_name = "FILE")]
    pub params: Vec<String>,
    /// One parameter, repeatable, applied after every file, as the node's `--ros-args -p`
    /// (`-p filter.estimator:=jazwinski`; the value is YAML).
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    pub param: Vec<String>,
    /// The node the files' sections are matched against, as `-r __node:=` / `-r __ns:=` name it:
    /// `name` or `/namespace/name`. Default: the tool's node (nav_correction_node for replay,
    /// platform_sim for simulate).
    #[arg(long, value_name = "NAME")]
    pub node_name: Option<String>,
}

impl ParamArgs {
    /// Whether no parameter was given at all.
    pub fn is_empty(&self) -> bool {
        self.params.is_empty() && self.param.is_empty()
    }
}

/// Files then `-p`s, for the node `default_node` unless `--node-name`; a shorthand file is the
/// node's group `shorthand_group`.
fn gather(a: &ParamArgs, default_node: &str, shorthand_group: &str) -> Result<Params, String> {
    let fqn = node_fqn(a.node_name.as_deref().unwrap_or(default_node)).map_err(|e| format!("--node-name: {e}"))?;
    let mut p = Params::new(&fqn);
    for path in &a.params {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
        p.add_file(path, &text, shorthand_group).map_err(|e| e.to_string())?;
    }
    for arg in &a.param {
        p.add_override(arg).map_err(|e| e.to_string())?;
    }
    Ok(p)
}

/// The settings `nav_correction_node` would run with these parameters (all of them checked as
/// the node checks them): its pipeline and frames; the defaults when none are given.
pub fn node_settings(a: &ParamArgs) -> Result<NodeSettings, String> {
    let p = gather(a, "nav_correction_node", "filter")?;
    p.node_settings().map_err(|e| e.to_string())
}

/// platform_sim's settings from these parameters, or `None` when none are given.
pub fn sim_settings(a: &ParamArgs) -> Result<Option<SimSettings>, String> {
    if a.is_empty() {
        return Ok(None);
    }
    let p = gather(a, "platform_sim", "")?;
    p.sim_settings().map(Some).map_err(|e| e.to_string())
}
