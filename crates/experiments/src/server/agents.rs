//! The playground's agents, loaded once and shared by every request (concurrent queries of one
//! agent run side by side: answering reads it only), grouped by world: agents of one world share
//! one exact scorer (each spec's optimum and random value solved once for all of
//! them), and each world has a few example specs from its test set.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use agent::query::{QueryAgent, same_world};
use agent::score::scoring::Scorer;
use burn::tensor::Device;
use morl_env::MoEnv;
use serde_json::{Value, json};

use crate::Failure;
use crate::inputs::agentfile::{self, AnyAgent};
use crate::inputs::specs::{self, SpecSetDef, TENTHS};

/// Example specs shown per world: the shortest [`EXAMPLES`] of the first [`EXAMPLES_FROM`] of
/// its shipped test split (short ones read at a glance), in the split's order.
const EXAMPLES: usize = 8;
const EXAMPLES_FROM: usize = 100;

/// One served agent: its name (the shipped name, or the file's stem) and its world's index.
pub struct Served {
    /// What requests call it.
    pub name: String,
    /// The index of its world in [`Agents::worlds`].
    pub world: usize,
    /// The agent with its world's shared scorer.
    pub query: QueryAgent,
}

/// One world: its id (`nav-12x12-o3`), its scorer and its example specs (canonical texts).
pub struct ServedWorld {
    /// The id the page and the URL name it by.
    pub id: String,
    /// Its exact scorer, shared by its agents.
    pub scorer: Arc<Scorer<morl_env::World>>,
    /// A few specs of its test split.
    pub examples: Vec<String>,
}

/// Every served agent, grouped by world.
pub struct Agents {
    agents: Vec<Served>,
    worlds: Vec<ServedWorld>,
    /// [`Agents::listing`], built once.
    listing: Value,
}

/// The name a served agent is called by: the stem of its file (a shipped agent's name is that
/// stem already).
fn agent_name(arg: &Path) -> String {
    arg.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| arg.display().to_string())
}

/// The example specs of the shipped test split for `objectives` (none when no set has that many
/// objectives), as canonical texts.
fn examples(objectives: usize) -> Result<Vec<String>, Failure> {
    let Some(def) = SpecSetDef::find(objectives, TENTHS) else {
        return Ok(Vec::new());
    };
    let file = specs::assets_dir()
        .join("specs")
        .join(def.file_name("test"));
    let texts: Vec<String> = specs::read_spec_file(&file, objectives)?
        .iter()
        .take(EXAMPLES_FROM)
        .map(|s| s.to_string())
        .collect();
    Ok(shortest(texts, EXAMPLES))
}

/// The `n` shortest of `texts` (the earlier of equally long ones), in their order.
fn shortest(texts: Vec<String>, n: usize) -> Vec<String> {
    let mut by_len: Vec<usize> = (0..texts.len()).collect();
    by_len.sort_by_key(|&i| texts[i].chars().count());
    by_len.truncate(n);
    by_len.sort_unstable();
    by_len.into_iter().map(|i| texts[i].clone()).collect()
}

impl Agents {
    /// Loads the agents `args` name (files or shipped names; none: every shipped agent).
    ///
    /// # Errors
    /// An agent that cannot be loaded, two of the same name, or none at all.
    pub fn load(args: &[PathBuf], device: &Device) -> Result<Agents, Failure> {
        let args: Vec<PathBuf> = if args.is_empty() {
            agentfile::shipped_names()
                .into_iter()
                .map(PathBuf::from)
                .collect()
        } else {
            args.to_vec()
        };
        let loaded = args
            .iter()
            .map(|a| Ok((agent_name(a), agentfile::load_any(a, device)?)))
            .collect::<Result<Vec<_>, Failure>>()?;
        Agents::new(loaded, device)
    }

    /// Serves `loaded` (name, agent), in that order; agents of the same world share its scorer.
    ///
    /// # Errors
    /// Two agents of the same name, or no agent.
    pub fn new(loaded: Vec<(String, AnyAgent)>, device: &Device) -> Result<Agents, Failure> {
        if loaded.is_empty() {
            return Err(Failure::input(
                "error: no agent to serve (give one with --agent, or ship one in assets/agents)",
            ));
        }
        let mut out = Agents {
            agents: Vec::new(),
            worlds: Vec::new(),
            listing: Value::Null,
        };
        for (name, agent) in loaded {
            if out.get(&name).is_some() {
                return Err(Failure::input(format!(
                    "error: two agents are named `{name}`; each served agent needs its own name"
                )));
            }
            let world = match out
                .worlds
                .iter()
                .position(|w| same_world(w.scorer.model(), &agent.env))
            {
                Some(i) => i,
                None => out.add_world(&agent.env)?,
            };
            let scorer = out.worlds[world].scorer.clone();
            let query = QueryAgent::with_scorer(agent, scorer, device.clone())?;
            out.agents.push(Served { name, world, query });
        }
        out.listing = out.listing_of();
        Ok(out)
    }

    /// Adds the world of `env` with a new scorer; returns its index.
    fn add_world(&mut self, env: &morl_env::World) -> Result<usize, Failure> {
        let base = format!("{}-o{}", env.name(), env.n_objectives());
        // Another world of the same name and objectives (another map of the same size).
        let taken = |id: &str| self.worlds.iter().any(|w| w.id == id);
        let id = (1..)
            .map(|i| match i {
                1 => base.clone(),
                i => format!("{base}-{i}"),
            })
            .find(|id| !taken(id))
            .unwrap_or(base);
        self.worlds.push(ServedWorld {
            id,
            scorer: Arc::new(Scorer::new(env.clone())?),
            examples: examples(env.n_objectives())?,
        });
        Ok(self.worlds.len() - 1)
    }

    /// The agent called `name`.
    pub fn get(&self, name: &str) -> Option<&Served> {
        self.agents.iter().find(|a| a.name == name)
    }

    /// The served agents' names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.agents.iter().map(|a| a.name.as_str()).collect()
    }

    /// The listing of `GET /api/agents`: each world (its id, environment, objectives and their
    /// names, whether it is a navigation grid and its side, example specs) with its agents (name,
    /// label, kind, steps trained).
    pub fn listing(&self) -> &Value {
        &self.listing
    }

    fn listing_of(&self) -> Value {
        let worlds: Vec<Value> = self
            .worlds
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let env = w.scorer.model();
                let agents: Vec<Value> = self
                    .agents
                    .iter()
                    .filter(|a| a.world == i)
                    .map(|a| {
                        let meta = &a.query.agent().meta;
                        json!({
                            "name": a.name,
                            "label": meta.label,
                            "kind": meta.kind,
                            "step": meta.step,
                        })
                    })
                    .collect();
                json!({
                    "id": w.id,
                    "env": env.name(),
                    "objectives": env.n_objectives(),
                    "objective_names": env.objective_names(),
                    "grid": env.as_nav().is_some(),
                    "size": env.as_nav().map(|n| n.size()),
                    "examples": w.examples,
                    "agents": agents,
                })
            })
            .collect();
        json!({ "worlds": worlds })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn examples_are_the_shortest_in_their_order() {
        let texts = ["o1 & o2", "o1", "!o2", "o1 | o2 & o1", "o2"].map(String::from);
        assert_eq!(shortest(texts.to_vec(), 3), ["o1", "!o2", "o2"]);
        assert_eq!(shortest(texts.to_vec(), 9).len(), 5);
        let ex = examples(3).unwrap();
        assert_eq!(ex.len(), EXAMPLES);
        assert!(ex.iter().all(|e| spec_lang::parse_for(e, 3).is_ok()));
        assert!(
            examples(5).unwrap().is_empty(),
            "no shipped set for 5 objectives"
        );
    }
}
